"""``python -m drivers.robot``: serve a bridge with a backend of your own.

``python -m drivers.robot --endpoint E --backend MODULE:FACTORY [--lockstep] [--curve DIR]``;
prints ``serving on ENDPOINT`` on stderr once bound (what :mod:`drivers.process` waits for).
"""

import argparse
import logging
import sys

import zmq

from drivers.factories import load_factory
from drivers.robot.bridge import Bridge
from drivers.security import load_server_keys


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
    p.add_argument("--curve", metavar="DIR", help="CurveZMQ with the keys in DIR")
    p.add_argument("--allow-remote", action="store_true", help="allow a non-loopback endpoint")
    p.add_argument("--max-seconds", type=float, help="stop after this long")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        backend = load_factory(args.backend, "backend")()
        keys = load_server_keys(args.curve) if args.curve else None
        bridge = Bridge(
            backend, args.endpoint, mode=args.mode or "realtime", curve=keys,
            allow_remote=args.allow_remote,
        )  # fmt: skip
        bound = bridge.open()
    except (ValueError, zmq.ZMQError) as e:
        print(f"bridge: error: {e}", file=sys.stderr)
        return 2
    print(f"serving on {bound}", file=sys.stderr, flush=True)
    try:
        bridge.run(max_seconds=args.max_seconds)
    except KeyboardInterrupt:
        pass
    finally:
        bridge.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
