"""``tribots bench TARGET``: run one benchmark and print its figures.

Each benchmark is a function returning a flat dict of figures; a package adds one by adding
an entry to ``BENCHES`` (a name and the dotted path of the function, imported when run).
"""

import argparse
import importlib

from tribots.cli.common import UsageError, add_command, bounded, emit

BENCHES: dict[str, tuple[str, str]] = {
    "sim": ("tribots.benchmarks.sim", "bench_sim"),
    "train": ("tribots.benchmarks.train", "bench_train"),
    "link": ("tribots.benchmarks.link", "bench_link"),
    "worldmodel": ("tribots.benchmarks.worldmodel", "bench_worldmodel"),
    "tree": ("tribots.benchmarks.tree", "bench_tree"),
    "loop": ("tribots.benchmarks.loop", "bench_loop"),
    "gym": ("tribots.benchmarks.gym", "bench_gym"),
    "startup": ("tribots.benchmarks.startup", "bench_startup"),
}
"""name -> (module, function); the function takes no arguments and returns a dict."""


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "bench", "run a benchmark and print its figures", run)
    p.add_argument("target", choices=sorted(BENCHES), help="what to measure")
    p.add_argument(
        "--view",
        action="store_true",
        help="loop only: also serve the live view to a viewer, and set the loop's compute p99 "
        "with the view publishing beside without, in the same run",
    )
    p.add_argument(
        "--seconds",
        type=bounded(float, 1.0, 3600.0),
        metavar="S",
        help="loop only: how long the real-time run is (default 60)",
    )


def run(args: argparse.Namespace) -> int:
    module, func = BENCHES[args.target]
    if (args.view or args.seconds is not None) and args.target != "loop":
        raise UsageError("--view and --seconds go with tribots bench loop")
    kw: dict[str, object] = {"view": True} if args.view else {}
    if args.seconds is not None:
        kw["seconds"] = args.seconds
    result = {"bench": args.target, **getattr(importlib.import_module(module), func)(**kw)}
    text = "\n".join(f"{k}: {_fmt_value(v)}" for k, v in result.items())
    emit(args, result, text)
    return 0


def _fmt_value(v: object) -> str:
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_fmt_value(x) for x in v)
    return str(v)
