"""``tribots log info|export|timeline LOG``: open a link log (``tribots run --record LOG``)."""

import argparse
from pathlib import Path

from tribots.cli.common import UsageError, add_command, emit


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "log",
        "look into a link log written with --record: a summary, tables, MCAP, a timeline",
        _no_action,
    )
    acts = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    info = acts.add_parser(
        "info", help="duration, frames, commands, gaps, drops, reconnects, controller, episodes"
    )
    info.add_argument("log", metavar="LOG")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.set_defaults(fn=run_info)
    ex = acts.add_parser(
        "export", help="one CSV table per record kind (--csv DIR) and/or an MCAP file (--mcap)"
    )
    ex.add_argument("log", metavar="LOG")
    ex.add_argument("--csv", metavar="DIR", help="folder for the CSV tables (made if missing)")
    ex.add_argument(
        "--mcap", metavar="FILE", help="MCAP file for Foxglove (needs pip install tribots[logs])"
    )
    ex.add_argument("--json", action="store_true", help="print one JSON object")
    ex.set_defaults(fn=run_export)
    tl = acts.add_parser(
        "timeline", help="a PNG of the behaviour in control over time, each switch with its reason"
    )
    tl.add_argument("log", metavar="LOG")
    tl.add_argument("--out", metavar="PNG", help="picture file (default: LOG with .timeline.png)")
    tl.add_argument("--json", action="store_true", help="print one JSON object")
    tl.set_defaults(fn=run_timeline)


def _no_action(args: argparse.Namespace) -> int:  # argparse requires an action first
    raise UsageError("say what to do: info, export or timeline")


def _load(path: str):
    from drivers.record import LogError
    from tribots.logs.info import load_log

    try:
        return load_log(path)
    except LogError as e:
        raise UsageError(str(e)) from None


def run_info(args: argparse.Namespace) -> int:
    from tribots.logs.info import log_info

    info = log_info(args.log, _load(args.log))
    emit(args, info.as_dict(), "\n".join(info.lines()))
    return 0


def _writable(path: str, what: str) -> None:
    parent = Path(path).expanduser().absolute().parent
    if not parent.is_dir():
        raise UsageError(f"{what} {path}: no such folder to write into")


def run_export(args: argparse.Namespace) -> int:
    if not args.csv and not args.mcap:
        raise UsageError("say what to write: --csv DIR and/or --mcap FILE")
    log = _load(args.log)
    data: dict = {"log": args.log}
    lines = []
    if log.problem:
        lines.append(f"note: {args.log} ends early: {log.problem}")
        data["problem"] = log.problem
    if args.csv:
        from tribots.logs.export_csv import export_csv

        if Path(args.csv).exists() and not Path(args.csv).is_dir():
            raise UsageError(f"--csv {args.csv}: a file, not a folder")
        _writable(args.csv, "--csv")
        try:
            files = export_csv(log, args.csv)
        except OSError as e:
            raise UsageError(f"--csv {args.csv}: cannot write ({e.strerror or e})") from None
        data["csv"] = {k: {"file": f, "rows": n} for k, (f, n) in files.items()}
        lines.append(f"csv: {len(files)} tables in {args.csv}")
        lines += [f"  {f}  {n} rows" for f, n in files.values()]
    if args.mcap:
        try:
            import mcap  # noqa: F401
        except ImportError:
            raise UsageError(
                "--mcap needs the mcap package: pip install 'tribots[logs]' (or pip install mcap)"
            ) from None
        from tribots.logs.export_mcap import export_mcap

        _writable(args.mcap, "--mcap")
        try:
            topics = export_mcap(log, args.mcap)
        except OSError as e:
            raise UsageError(f"--mcap {args.mcap}: cannot write ({e.strerror or e})") from None
        data["mcap"] = {"file": args.mcap, "topics": topics}
        lines.append(f"mcap: {args.mcap} ({sum(topics.values())} messages)")
        lines += [f"  {t}  {n}" for t, n in topics.items()]
    emit(args, data, "\n".join(lines))
    return 0


def run_timeline(args: argparse.Namespace) -> int:
    from tribots.logs.timeline import NoDecisions, plot_timeline

    log = _load(args.log)
    out = args.out or str(Path(args.log).with_suffix("")) + ".timeline.png"
    _writable(out, "--out")
    try:
        path, sw = plot_timeline(log, out, title=f"tribots log timeline: {Path(args.log).name}")
    except NoDecisions as e:
        raise UsageError(f"{args.log}: {e}") from None
    except OSError as e:
        raise UsageError(f"--out {out}: cannot write ({e.strerror or e})") from None
    data = {"log": args.log, "picture": str(path), "switches": [s.__dict__ for s in sw]}
    lines = [f"timeline: {path} ({len(sw)} switches)"]
    if log.problem:
        lines.append(f"note: {args.log} ends early: {log.problem}")
    emit(args, data, "\n".join(lines))
    return 0
