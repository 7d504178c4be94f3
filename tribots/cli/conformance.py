"""``tribots conformance ENDPOINT``: check a robot-side peer against docs/protocol.md."""

import argparse
import sys

from tribots.cli.common import UsageError, add_command, bounded, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "conformance", "check a robot-side peer against the link protocol", run)
    p.add_argument("endpoint", metavar="ENDPOINT", help="the peer, e.g. tcp://127.0.0.1:5555")
    p.add_argument("--curve", metavar="DIR", help="CurveZMQ with the controller keys in DIR")
    p.add_argument(
        "--timeout",
        type=bounded(float, 0.01, 60.0),
        default=2.0,
        help="longest wait for one answer (default 2 s)",
    )


def run(args: argparse.Namespace) -> int:
    from drivers.conformance.runner import run_conformance, summary
    from drivers.security import KeyFileError, load_client_keys

    if not args.endpoint.startswith(("tcp://", "ipc://", "inproc://")):
        raise UsageError(f"endpoint {args.endpoint!r} must be tcp://HOST:PORT or ipc://PATH")
    keys = None
    if args.curve:
        try:
            keys = load_client_keys(args.curve)
        except KeyFileError as e:
            raise UsageError(str(e)) from None

    def progress(c) -> None:
        if not args.json:
            return
        mark = {True: "pass", False: "FAIL", None: "skip"}[c.passed]
        sys.stderr.write(f"  {mark} {c.name}\n")

    checks = run_conformance(args.endpoint, keys, timeout=args.timeout, progress=progress)
    data = {"endpoint": args.endpoint, **summary(checks)}
    lines = [f"conformance of {args.endpoint} with docs/protocol.md:"]
    for c in checks:
        mark = {True: "pass", False: "FAIL", None: "skip"}[c.passed]
        lines.append(f"  {mark:4}  {c.name:20} {c.detail}")
    lines.append(
        f"{data['n_pass']} passed, {data['n_fail']} failed, {data['n_skip']} skipped: "
        + ("CONFORMS" if data["passed"] else "DOES NOT CONFORM")
    )
    emit(args, data, "\n".join(lines))
    return 0 if data["passed"] else 1
