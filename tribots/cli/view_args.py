"""``--view``, ``--view-port`` and ``--view-host`` of ``tribots run`` and ``tribots replay``,
and starting the view's server for them (:mod:`tribots.view`, imported only with --view)."""

import argparse
import contextlib
from collections.abc import Callable, Iterator
from typing import Any

from tribots.cli.common import UsageError, bounded, emit

DEFAULT_PORT = 8766
"""The port ``--view`` serves on unless told (``ViewServer`` itself takes any free one)."""


def add_view_args(g: Any, what: str) -> None:
    g.add_argument(
        "--view",
        action="store_true",
        help=f"serve a live view of {what} in the browser (the field, the tree and why each "
        "option was passed over, the cycle timing); prints its URL",
    )
    g.add_argument(
        "--view-port",
        type=bounded(int, 0, 65535),
        default=DEFAULT_PORT,
        metavar="P",
        help=f"with --view: the port (default {DEFAULT_PORT}; 0: any free one)",
    )
    g.add_argument(
        "--view-host",
        default="127.0.0.1",
        metavar="ADDR",
        help="with --view: the address to serve on (default 127.0.0.1, loopback only)",
    )


def check_view_args(args: argparse.Namespace) -> None:
    given = args.view_port != DEFAULT_PORT or args.view_host != "127.0.0.1"
    if given and not args.view:
        raise UsageError("--view-port and --view-host go with --view")


@contextlib.contextmanager
def serving(args: argparse.Namespace, source: Any, say: Callable[[str], None]) -> Iterator[Any]:
    """The view's server for ``source`` while the block runs; its URL said first."""
    from tribots.view.server import ViewServer

    server = ViewServer(source, host=args.view_host, port=args.view_port)
    try:
        url = server.start()
    except OSError as e:
        where = f"{args.view_host}:{args.view_port}"
        raise UsageError(f"--view: cannot serve on {where}: {e}") from None
    say(f"view: {url} (open it in a browser)")
    try:
        yield server
    finally:
        server.stop()


def live_run(
    args: argparse.Namespace, opts: Any, run_job: Callable[..., dict], say: Callable[[str], None]
) -> dict:
    """``run_job`` with the loop publishing to a live view; the view's counts in the result."""
    from tribots.view.publisher import Publisher
    from tribots.view.sources import LiveSource

    pub = Publisher()
    info = {"what": f"tribots run ({opts.scenario})", "backend": opts.backend}
    with serving(args, LiveSource(pub, info), say) as server:
        data = run_job(opts, say=say, observer=pub)
        v = {"url": server.url, **pub.counts(), **server.stats()}
    data["view"] = v
    say(
        f"view: {v['taken']} of {v['published']} cycles sent to {v['connected']} viewer(s) "
        f"({v['superseded']} superseded, {v['dropped']} dropped for slow viewers, "
        f"{v['disconnected_slow']} disconnected for not reading)"
    )
    return data


def replay_view(args: argparse.Namespace, spec: str, step: Any) -> int:
    """``tribots replay LOG --view``: the log re-run through ``step``, served with a time
    slider until Ctrl-C; then what was shown."""
    import sys
    import time

    from drivers.record import LogError
    from tribots.runtime.session import StopSignals
    from tribots.view.recorded import load_recorded
    from tribots.view.sources import ReplaySource

    out = sys.stderr if args.json else sys.stdout

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    try:
        rec = load_recorded(args.log, step)
        source = ReplaySource(rec.snapshots, {"what": f"replay of {args.log}"}, rec.recorded)
    except (OSError, LogError, ValueError) as e:
        raise UsageError(f"{args.log}: {e}") from None
    differ = sum(  # a log without decision records (older ones) says nothing of the leaf
        1
        for s, r in zip(rec.snapshots, rec.recorded, strict=True)
        if r and r.get("leaf", s.leaf) != s.leaf
    )
    say(
        f"replayed {len(rec.snapshots)} frames of {args.log} through {spec}: "
        f"{len(rec.report.differences)} commands and {differ} decisions differ from the log"
        + (f" ({rec.truncated} later frames not shown)" if rec.truncated else "")
    )
    with StopSignals() as stop, serving(args, source, say) as server:
        say("Ctrl-C to stop")
        while not stop():
            time.sleep(0.1)
        v = {"url": server.url, **server.stats()}
    data = {
        "log": args.log,
        "controller": spec,
        "frames": len(rec.snapshots),
        "not_shown": rec.truncated,
        "commands_differ": len(rec.report.differences),
        "decisions_differ": differ,
        "view": v,
    }
    text = (
        f"view: {v['seeks']} seeks from {v['connected']} viewer(s) "
        f"({v['seeks_clamped']} out of range, {v['bad_messages']} bad messages)"
    )
    emit(args, data, text)
    return 0
