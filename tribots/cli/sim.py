"""``tribots sim serve``: the simulator as the robot-side peer of the ZeroMQ link."""

import argparse
import signal
import sys
import threading

from tribots.cli.common import (
    SEED_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "sim", "the simulator as a robot-side peer of the link", _no_action)
    ssub = p.add_subparsers(dest="sim_command", required=True, metavar="ACTION")
    s = ssub.add_parser(
        "serve",
        help="serve the simulator on an endpoint (docs/protocol.md)",
        description="Serve the simulator as the robot-side peer: frames out, commands in, "
        "with the motor watchdog. Prints 'serving on ENDPOINT' on stderr when ready; stops "
        "on Ctrl-C, SIGTERM or after --max-seconds, then prints its statistics.",
    )
    s.add_argument("--json", action="store_true", help="print the final statistics as JSON")
    s.add_argument(
        "--endpoint",
        default="tcp://127.0.0.1:5555",
        help="where to bind: tcp://127.0.0.1:PORT (PORT may be *), ipc://PATH "
        "(default: tcp://127.0.0.1:5555)",
    )
    s.add_argument("--preset", default="lattice", help=f"one of {preset_names()} (default lattice)")
    g = s.add_mutually_exclusive_group()
    g.add_argument(
        "--realtime",
        dest="mode",
        action="store_const",
        const="realtime",
        help="a frame every 40 ms of wall time (default)",
    )
    g.add_argument(
        "--lockstep",
        dest="mode",
        action="store_const",
        const="lockstep",
        help="one cycle and one frame per command (fast tests)",
    )
    s.add_argument("--noisy", action="store_true", help="sensor noise of a real robot (seeded)")
    s.add_argument(
        "--seed",
        type=bounded(int, 0, SEED_MAX),
        default=1,
        help="seed of noise and cases (default 1)",
    )
    s.add_argument(
        "--auto-reset", action="store_true", help="start the next case when an episode ends"
    )
    s.add_argument("--curve", metavar="DIR", help="CurveZMQ with keys from `tribots keys generate`")
    s.add_argument(
        "--allow-remote", action="store_true", help="allow binding a non-loopback address"
    )
    s.add_argument(
        "--max-seconds", type=bounded(float, 0.001, 1e7), help="stop after this many seconds"
    )
    s.set_defaults(fn=run_serve)


def _no_action(args: argparse.Namespace) -> int:  # pragma: no cover - argparse requires ACTION
    raise UsageError("say what to do: tribots sim serve ...")


def run_serve(args: argparse.Namespace) -> int:
    import zmq

    from drivers.process import exit_with_parent
    from drivers.security import KeyFileError, check_bind_endpoint
    from tribots.evaluation.sim_server import serve

    preset = preset_arg(args.preset)
    try:
        check_bind_endpoint(args.endpoint, args.allow_remote)
    except ValueError as e:
        raise UsageError(str(e)) from None
    stop = threading.Event()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    exit_with_parent()

    def ready(endpoint: str) -> None:
        print(f"serving on {endpoint}", file=sys.stderr, flush=True)

    _log_to_stderr()
    try:
        stats = serve(
            args.endpoint,
            preset,
            mode=args.mode or "realtime",
            noisy=args.noisy,
            seed=args.seed,
            auto_reset=args.auto_reset,
            curve_dir=args.curve,
            allow_remote=args.allow_remote,
            max_seconds=args.max_seconds,
            on_ready=ready,
            stop=stop,
        )
    except KeyFileError as e:
        raise UsageError(str(e)) from None
    except zmq.ZMQError as e:
        raise UsageError(f"cannot serve on {args.endpoint}: {e}") from None
    except KeyboardInterrupt:
        stats = {"interrupted": True}
    finally:
        signal.signal(signal.SIGTERM, old)
    data = {"endpoint": args.endpoint, "preset": preset.name, **stats}
    text = (
        f"served {preset.name} on {data['endpoint']}: {stats.get('frames_sent', 0)} frames, "
        f"{stats.get('commands', 0)} commands, {stats.get('watchdog_stops', 0)} watchdog stops, "
        f"{stats.get('dropped', {}).get('total', 0)} bad messages dropped"
    )
    emit(args, data, text)
    return 0


def _log_to_stderr() -> None:
    import logging

    root = logging.getLogger("drivers")
    if not root.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        root.addHandler(h)
        root.setLevel(logging.INFO)
