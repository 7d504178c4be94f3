"""The ``--serve`` half of ``tribots replay`` (:mod:`tribots.logs.serve` does the work)."""

import argparse

from tribots.cli.common import UsageError, emit


def run_serve(args: argparse.Namespace) -> int:
    import sys

    from drivers.record import LogError
    from tribots.logs.info import load_log
    from tribots.logs.serve import log_bridge, serve

    try:
        log = load_log(args.log)
    except LogError as e:
        raise UsageError(str(e)) from None
    try:
        bridge = log_bridge(log, args.serve, args.realtime, args.allow_remote)
    except LogError as e:
        raise UsageError(f"{args.log}: {e}") from None
    except ValueError as e:  # the endpoint
        raise UsageError(f"--serve {args.serve}: {e}") from None
    try:
        bridge.open()
    except Exception as e:  # noqa: BLE001 - zmq's bind errors: one line, not a traceback
        raise UsageError(f"--serve {args.serve}: cannot bind ({e})") from None
    n = len(bridge.backend.frames)
    print(
        f"serving {n} frames of {args.log} on {bridge.bound} "
        f"({'at their logged pace' if args.realtime else 'one per command'}); "
        "start a controller on it (Ctrl-C to stop)",
        file=sys.stderr if args.json else sys.stdout,
        flush=True,
    )
    rep = serve(bridge, log)  # Ctrl-C ends it early, with the report
    data = {"log": args.log, **rep.__dict__}
    if log.problem:
        data["problem"] = log.problem
    text = (
        f"played {rep.frames_sent} of {rep.frames_in_log} frames to the controller on "
        f"{rep.endpoint}; it sent {rep.commands_received} commands "
        f"(the log has {rep.commands_in_log})"
        + ("" if rep.finished else "; stopped before the end of the log")
    )
    emit(args, data, text)
    return 0
