"""``tribots drive ENDPOINT``: run a controller step on a robot side, through the control loop.

A controller process for tests and field checks: each frame goes to the step
(``--controller MODULE:FACTORY``, default the naive ``drivers.steps:DriveAtBall``), its command
back to the robot side; ``--record LOG`` logs everything for ``tribots replay``.
"""

import argparse
import sys

from tribots.cli.common import UsageError, add_command, bounded, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "drive", "run a controller step (frame -> command) on a robot side over the link", run
    )
    p.add_argument("endpoint", metavar="ENDPOINT", help="the robot side, e.g. tcp://127.0.0.1:5555")
    p.add_argument(
        "--controller",
        metavar="MODULE:FACTORY",
        default="drivers.steps:DriveAtBall",
        help="factory of the controller step, called with no arguments "
        "(default: drivers.steps:DriveAtBall)",
    )
    p.add_argument(
        "--seconds", type=bounded(float, 0.001, 1e7), default=10.0, help="run this long (10)"
    )
    p.add_argument("--cycles", type=bounded(int, 1, 10**9), help="stop after this many commands")
    p.add_argument("--record", metavar="LOG", help="record frames and commands to LOG")
    p.add_argument("--curve", metavar="DIR", help="CurveZMQ with the controller keys in DIR")
    p.add_argument("--reset-on-end", action="store_true", help="reset a simulator's episodes")


def run(args: argparse.Namespace) -> int:
    import logging

    from drivers.factories import load_factory
    from drivers.process import exit_with_parent
    from drivers.security import KeyFileError, load_client_keys
    from tribots.runtime.drive import drive
    from tribots.runtime.loop import LinkError
    from tribots.runtime.session import StopSignals

    if not args.endpoint.startswith(("tcp://", "ipc://", "inproc://")):
        raise UsageError(f"endpoint {args.endpoint!r} must be tcp://HOST:PORT or ipc://PATH")
    try:
        step = load_factory(args.controller, "controller")()
        keys = load_client_keys(args.curve) if args.curve else None
    except (ValueError, KeyFileError) as e:
        raise UsageError(str(e)) from None
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    recorder = None
    if args.record:
        from drivers.record import Recorder

        recorder = Recorder(args.record, {"controller": args.controller, "endpoint": args.endpoint})
    print(f"controller on {args.endpoint}", file=sys.stderr, flush=True)
    try:
        with StopSignals() as signals:
            exit_with_parent()
            rep = drive(
                args.endpoint, step, seconds=args.seconds, max_commands=args.cycles,
                curve=keys, recorder=recorder, reset_on_end=args.reset_on_end, stop=signals,
            )  # fmt: skip
    except LinkError as e:
        print(f"tribots drive: {e}", file=sys.stderr)
        return 1
    loop = rep.loop.summary() if rep.loop is not None else None
    data = {
        "endpoint": args.endpoint,
        "controller": args.controller,
        "commands": rep.commands,
        "loop": loop,
        "link": rep.link,
        **rep.stopped,
    }
    text = f"controller: {rep.commands} commands to {args.endpoint}" + (
        f" ({loop['cycles']} cycles, {loop['stale_cycles']} stale)" if loop else ", no robot side"
    )
    emit(args, data, text)
    return 0
