"""``tribots train``: learn an intercept policy by Q-learning and write a policy file."""

import argparse
from pathlib import Path

from tribots.cli.common import (
    EVAL_CASES_MAX,
    SEED_MAX,
    TRAIN_STEPS_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)
from tribots.core.progress import ProgressLine
from tribots.core.report import pct, seconds


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "train", "learn an intercept policy by Q-learning in simulation", run)
    p.add_argument(
        "--preset", default="lattice", help=f"one of {preset_names()} (default: lattice)"
    )
    p.add_argument(
        "--steps",
        type=bounded(int, 1, TRAIN_STEPS_MAX),
        default=10_000_000,
        help=f"transitions (default: 1e7; at most {TRAIN_STEPS_MAX:.0e})",
    )
    p.add_argument(
        "--seed",
        type=bounded(int, 0, SEED_MAX),
        default=1,
        help="seed of the training run (default: 1)",
    )
    p.add_argument("--out", required=True, help="policy file to write")
    p.add_argument(
        "--map",
        choices=["grid", "lattice", "contact"],
        help="approximator (default: grid on the grid preset, else lattice); contact: a "
        "lattice with the paper's number of knots crowded where the intercept is decided, "
        "trained with restarts near the ball",
    )
    p.add_argument(
        "--restart",
        type=bounded(float, 0.0, 1.0),
        help="share of training trajectories that restart from a state visited near the ball "
        "(default: 0.3 with --map contact, else 0)",
    )
    p.add_argument(
        "--mode",
        choices=["trajectory", "transition"],
        default="trajectory",
        help="trajectories from random starts (default), or single transitions from map nodes",
    )
    p.add_argument("--no-mirror", action="store_true", help="do not use the mirror symmetry")
    p.add_argument(
        "--compensate",
        action=argparse.BooleanOptionalAction,
        help="decide on the state predicted to when the action takes effect (default: on for "
        "presets with delays)",
    )
    p.add_argument(
        "--eval-every",
        type=bounded(int, 0, TRAIN_STEPS_MAX),
        help="score the greedy policy every N steps (default: steps/10; 0: never)",
    )
    p.add_argument(
        "--eval-cases",
        type=bounded(int, 1, EVAL_CASES_MAX),
        default=10_000,
        help="test cases per evaluation during training (default: 10000)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace) -> int:
    from tribots.core.policyfile import PolicyFile, save_policy
    from tribots.learning.layouts import CONTACT_TRAINING, map_spec
    from tribots.learning.train import train

    preset = preset_arg(args.preset)
    out = Path(args.out)
    if not out.parent.is_dir():
        raise UsageError(f"--out: folder {out.parent} does not exist")
    kind = args.map or ("grid" if preset.name == "grid" else "lattice")
    layout = "contact" if kind == "contact" else "paper"
    if layout == "contact":
        kind = "lattice"
        if args.no_mirror:
            raise UsageError("--map contact covers y >= 0 only: it cannot go with --no-mirror")
    spec = map_spec(preset, kind, layout, mirror=not args.no_mirror)
    settings = dict(CONTACT_TRAINING) if layout == "contact" else {}
    if args.restart is not None:
        settings["restart"] = args.restart
    eval_every = args.eval_every if args.eval_every is not None else max(args.steps // 10, 1)
    compensate = args.compensate
    if compensate is None:
        compensate = bool(preset.command_delay_cycles or preset.observation_delay_cycles)
    progress = None if args.quiet else ProgressLine()
    result = train(
        preset,
        spec,
        args.steps,
        args.seed,
        mode=args.mode,
        eval_every=eval_every,
        eval_cases=args.eval_cases,
        progress=progress,
        compensate=compensate,
        **settings,
    )
    if progress is not None:
        progress.end()
    meta = {
        "name": out.name,
        "steps": args.steps,
        "seed": args.seed,
        "mode": args.mode,
        "sizes": list(spec.sizes),
        "layout": layout,
        "settings": settings,
        "curve": result.curve,
    }
    save_policy(out, PolicyFile(result.qmap, spec.mirror, preset.name, meta, compensate))
    last = result.curve[-1] if result.curve else {}
    data = {
        "out": str(out),
        "preset": preset.name,
        "map": kind,
        "layout": layout,
        "settings": settings,
        "sizes": list(spec.sizes),
        "mirror": spec.mirror,
        "compensate": compensate,
        "mode": args.mode,
        "steps": args.steps,
        "seed": args.seed,
        "seconds": result.seconds,
        "transitions_per_s": result.stats["transitions_per_s"],
        "intercept": last.get("intercept"),
        "contact": last.get("contact"),
        "mean_time": last.get("mean_time"),
        "eval_cases": args.eval_cases,
        "curve": result.curve,
        "stats": result.stats,
    }
    text = (
        f"trained a {kind} map{' (knots dense at contact)' if layout == 'contact' else ''} "
        f"({'x'.join(map(str, spec.sizes))}"
        f"{', mirrored' if spec.mirror else ''}) on preset {preset.name}: {args.steps:,} steps "
        f"in {result.seconds:.1f} s ({result.stats['transitions_per_s'] / 1e6:.2f} M steps/s)\n"
    )
    if last:
        text += (
            f"  greedy policy on {args.eval_cases} test cases: intercept "
            f"{pct(last['intercept'])}, contact {pct(last['contact'])}, mean time "
            f"{seconds(last['mean_time'])}\n"
        )
    text += f"  wrote {out}; score it in full with: tribots eval --policy {out}"
    emit(args, data, text)
    return 0
