"""``tribots sweep``: train a grid of (experiment × seed × parameters), resumable, locally or
on Ray, and report each figure over the training seeds."""

import argparse
import os

from tribots.cli.common import EVAL_CASES_MAX, UsageError, add_command, bounded, emit
from tribots.core.progress import ProgressLine


def _epilog(p: argparse.ArgumentParser) -> None:
    """The epilog, which names every parameter (the trainer's load numba): for --help only."""
    from tribots.learning.sweep import known_parameters

    known = ", ".join(sorted(known_parameters()))
    p.epilog = (
        f"parameters for --set: {known}. Each run trains one map with one seed, scores its "
        "final greedy policy on the preset's standard test set (seed 2006) and is kept under "
        "OUT/runs/; a run already there is not redone. Results: OUT/runs.csv (one row per "
        "run) and OUT/summary.json (per group: mean, sd, min, max and a 95% Student "
        "t-interval over the seeds)."
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub,
        "sweep",
        "train a grid of experiments x seeds x parameters and report figures over seeds",
        run,
    )
    p.fill_help = _epilog  # type: ignore[attr-defined]  (see tribots.cli._Parser.format_help)
    p.add_argument(
        "--experiments",
        default="lattice",
        help="comma-separated keys of `tribots experiment paper` or `contact` (default: lattice)",
    )
    p.add_argument(
        "--seeds", default="1-5", help="training seeds: 1-5, 1,3,7 or 1-3,9 (default: 1-5)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=V[,V...]",
        help="a parameter's values, swept in every combination (repeatable)",
    )
    p.add_argument("--out", required=True, help="folder of the sweep (made if missing)")
    p.add_argument(
        "--cases",
        type=bounded(int, 1, EVAL_CASES_MAX),
        default=50_000,
        help="test cases per final score (default: 50000)",
    )
    p.add_argument(
        "--workers",
        type=bounded(int, 1, 1024),
        help="local worker processes; with --ray local, its CPUs "
        f"(default: the cores, {os.cpu_count()})",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run as Ray tasks: ray.init(address=ADDRESS); `local` starts a local instance, "
        "`auto` joins the running cluster (needs tribots[cluster])",
    )
    p.add_argument(
        "--lookahead",
        metavar="K[,K...]",
        help="also score each run's policy planning K actions ahead on the model (1..4), "
        "as `tribots eval --lookahead K` does; a finished sweep run again with it scores its "
        "policies without training them again",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from tribots.learning.sweep import (
        SweepError,
        expand,
        parse_depths,
        parse_experiments,
        parse_seeds,
        parse_sets,
        run_sweep,
        table,
    )
    from tribots.learning.sweep.ray_backend import INSTALL_HINT, ray_available

    if args.ray is not None and not ray_available():
        raise UsageError(INSTALL_HINT)
    try:
        sets = parse_sets(args.set)
        depths = parse_depths(args.lookahead) if args.lookahead is not None else []
        runs = expand(
            parse_experiments(args.experiments), parse_seeds(args.seeds), sets, args.cases
        )
        progress = None if args.quiet else ProgressLine()
        summary = run_sweep(
            runs,
            args.out,
            varied=list(sets),
            workers=args.workers,
            ray=args.ray,
            progress=progress,
            lookahead=depths,
        )
    except SweepError as e:
        raise UsageError(str(e)) from None
    except FileExistsError as e:
        raise UsageError(f"--out: {e}") from None
    if progress is not None:
        progress.end()
    emit(args, summary, table(summary))
    return 0
