"""``tribots experiment paper|contact``: re-run the paper's experiments (or ours beside them,
with the map resolved at contact), write plots and a table."""

import argparse

from tribots.cli.common import SEED_MAX, UsageError, add_command, bounded, emit
from tribots.core.report import pct, seconds


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "experiment", "re-run the paper's experiments and write plots and a table", run
    )
    p.add_argument(
        "which",
        choices=["paper", "contact"],
        help="the experiment set: the paper's, or the map resolved at contact",
    )
    p.add_argument("--out", default="experiments", help="output folder (default: experiments)")
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument(
        "--seed", type=bounded(int, 0, SEED_MAX), default=1, help="training seed (default: 1)"
    )
    p.add_argument(
        "--jobs", type=bounded(int, 1, 64), help="experiments run at once (default: 2 or cores)"
    )
    p.add_argument("--only", help="comma-separated experiment keys (default: all)")


def run(args: argparse.Namespace) -> int:
    from tribots.learning.experiments import run_paper

    only = [k.strip() for k in args.only.split(",")] if args.only else None
    try:
        summary = run_paper(
            args.out, quick=args.quick, seed=args.seed, jobs=args.jobs, only=only, which=args.which
        )
    except ValueError as e:
        raise UsageError(str(e)) from None
    lines = [f"wrote {args.out}/results.md, learning curves (.csv, .png) and policies"]
    for e in summary["experiments"]:
        f = e["final"]
        lines.append(
            f"  {e['key']:<20} intercept {pct(f['intercept'])} (paper "
            f"{pct(e['paper']['intercept'])}), contact {pct(f['contact'])}, mean time "
            f"{seconds(f['mean_time'])}"
        )
    lines.append(f"in {summary['seconds']:.0f} s")
    emit(args, summary, "\n".join(lines))
    return 0
