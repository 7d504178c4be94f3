"""``python -m drivers.robot``: serve a bridge with a backend of your own.

``python -m drivers.robot --endpoint E --backend MODULE:FACTORY [--robot FILE] [--lockstep]
[--curve DIR]``; prints ``serving on ENDPOINT`` on stderr once bound (what
:mod:`drivers.process` waits for). With ``--robot`` the robot file's watchdog timeout is the
bridge's, and a factory with a ``robot`` parameter is given the checked description
(``drivers.robot.description``): its kinematics, limits and motor-board connection.
"""

import argparse
import inspect
import logging
import signal
import sys
from typing import Any

import zmq

from drivers.factories import load_factory
from drivers.process import exit_with_parent
from drivers.protocol import WATCHDOG_S
from drivers.robot.bridge import Bridge
from drivers.security import load_server_keys

log = logging.getLogger("drivers.robot")


def make_backend(spec: str, robot: Any | None) -> Any:
    """Call the factory ``spec`` names; with ``robot=`` if it takes one and a file was given."""
    factory = load_factory(spec, "backend")
    if robot is None:
        return factory()
    try:
        takes = "robot" in inspect.signature(factory).parameters
    except (TypeError, ValueError):
        takes = False
    if not takes:
        log.warning("bridge: %s takes no 'robot'; the robot file sets the watchdog only", spec)
        return factory()
    return factory(robot=robot)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m drivers.robot", description="the robot-side bridge of the tribots link"
    )
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5555")
    p.add_argument(
        "--backend",
        default="drivers.robot.backends:DummyBackend",
        help="MODULE:FACTORY returning the backend (default: the dummy point robot)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--realtime", dest="mode", action="store_const", const="realtime")
    g.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep")
    p.add_argument(
        "--robot",
        metavar="FILE",
        help="robot description (robot.toml): the watchdog timeout, and given to a factory "
        "that takes 'robot' (kinematics, limits, the motor board's port)",
    )
    p.add_argument("--curve", metavar="DIR", help="CurveZMQ with the keys in DIR")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback endpoint")
    p.add_argument("--max-seconds", type=float, help="stop after this long")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        robot = None
        if args.robot:
            from drivers.robot.description import load_robot

            robot = load_robot(args.robot)
        backend = make_backend(args.backend, robot)
        keys = load_server_keys(args.curve) if args.curve else None
        bridge = Bridge(
            backend, args.endpoint, mode=args.mode or "realtime", curve=keys,
            allow_remote=args.allow_remote,
            watchdog_s=robot.watchdog_s if robot is not None else WATCHDOG_S,
        )  # fmt: skip
        bound = bridge.open()
    except (ValueError, OSError, zmq.ZMQError) as e:
        print(f"bridge: error: {e}", file=sys.stderr)
        return 2
    print(f"serving on {bound}", file=sys.stderr, flush=True)
    try:  # a service manager's stop (SIGTERM) stops the motors first, as Ctrl-C does
        signal.signal(signal.SIGTERM, _interrupt)
        exit_with_parent()  # a killed parent (a test run, a start script) stops us too
    except ValueError:  # not the main thread (called from a test or an embedding program)
        pass
    try:
        bridge.run(max_seconds=args.max_seconds)
    except KeyboardInterrupt:
        pass
    finally:
        bridge.close()
        try:
            backend.close()  # the backend's own resources: a serial port, a fake board
        except Exception:  # noqa: BLE001 - exiting anyway; say why
            log.exception("bridge: closing the backend failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
