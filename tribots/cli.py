"""The ``tribots`` command line: one argparse subcommand per job, each with ``--json``.

Subcommands print a short readable summary by default and one JSON object with ``--json``.
Errors a user can fix (an unknown preset, a bad file) end with exit code 2 and one line on
stderr, never a traceback.
"""

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence

import numpy as np


class UsageError(Exception):
    """A mistake in what the user asked for; reported as one line, exit code 2."""


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    if args.json:
        print(json.dumps(data, indent=2, default=_json_default))
    else:
        print(text)


def _json_default(o: object) -> object:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _clean_nan(d: dict) -> dict:
    """JSON has no NaN: report missing figures (e.g. a mean over no intercepts) as null."""
    out: dict = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
        elif isinstance(v, tuple | list):
            out[k] = [None if isinstance(x, float) and not math.isfinite(x) else x for x in v]
        else:
            out[k] = v
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _fmt_time(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.3f} s"


# ---------------------------------------------------------------- eval


def cmd_eval(args: argparse.Namespace) -> int:
    from sim import score_policy

    policy, trained_on = _load_policy(args.policy)
    preset = _preset(args.preset or trained_on or "lattice")
    if trained_on and trained_on != preset.name:
        print(
            f"note: {args.policy} was trained on preset {trained_on}, scoring it on {preset.name}",
            file=sys.stderr,
        )
    if args.cases <= 0:
        raise UsageError(f"--cases must be positive, got {args.cases}")
    s = score_policy(policy, preset, args.cases, args.seed)
    lo, hi = s.intercept_ci95
    clo, chi = s.contact_ci95
    tlo, thi = s.mean_time_ci95
    text = (
        f"policy {s.policy} on preset {s.preset}: {s.cases} cases (seed {s.seed}), "
        f"scored in {s.seconds:.2f} s\n"
        f"  intercept  {_pct(s.intercept)}  [{_pct(lo)}, {_pct(hi)}]  ({s.intercepts} cases)\n"
        f"  contact    {_pct(s.contact)}  [{_pct(clo)}, {_pct(chi)}]  "
        f"({s.bumps} touches that were not intercepts)\n"
        f"  mean time to intercept  {_fmt_time(s.mean_time)}  "
        f"[{_fmt_time(tlo)}, {_fmt_time(thi)}]\n"
        f"  timeouts   {s.timeouts}"
    )
    _emit(args, _clean_nan(s.to_dict()), text)
    return 0


# ---------------------------------------------------------------- train


def cmd_train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tribots.policyfile import PolicyFile, save_policy
    from tribots.train import paper_map, stderr_progress, train

    preset = _preset(args.preset)
    if args.steps <= 0:
        raise UsageError(f"--steps must be positive, got {args.steps}")
    out = Path(args.out)
    if not out.parent.exists():
        raise UsageError(f"--out: folder {out.parent} does not exist")
    kind = args.map or ("grid" if preset.name == "grid" else "lattice")
    spec = paper_map(preset, kind, mirror=not args.no_mirror)
    eval_every = args.eval_every if args.eval_every is not None else max(args.steps // 10, 1)
    progress = None if args.quiet else stderr_progress
    result = train(
        preset, spec, args.steps, args.seed, mode=args.mode, eval_every=eval_every,
        eval_cases=args.eval_cases, progress=progress,
    )
    if progress is not None and sys.stderr.isatty():
        sys.stderr.write("\n")
    meta = {
        "name": out.name,
        "steps": args.steps,
        "seed": args.seed,
        "mode": args.mode,
        "sizes": list(spec.sizes),
        "curve": result.curve,
        "stats": result.stats,
    }
    save_policy(out, PolicyFile(result.qmap, spec.mirror, preset.name, _clean_nan_deep(meta)))
    last = result.curve[-1] if result.curve else {}
    data = {
        "out": str(out),
        "preset": preset.name,
        "map": kind,
        "sizes": list(spec.sizes),
        "mirror": spec.mirror,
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
    }
    text = (
        f"trained a {kind} map ({'x'.join(map(str, spec.sizes))}"
        f"{', mirrored' if spec.mirror else ''}) on preset {preset.name}: {args.steps:,} steps "
        f"in {result.seconds:.1f} s ({result.stats['transitions_per_s'] / 1e6:.2f} M steps/s)\n"
    )
    if last:
        text += (
            f"  greedy policy on {args.eval_cases} test cases: intercept "
            f"{_pct(last['intercept'])}, contact {_pct(last['contact'])}, mean time "
            f"{_fmt_time(last['mean_time'])}\n"
        )
    text += f"  wrote {out}; score it in full with: tribots eval --policy {out}"
    _emit(args, _clean_nan_deep(data), text)
    return 0


def _clean_nan_deep(o: object) -> object:
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean_nan_deep(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean_nan_deep(v) for v in o]
    return o


# ---------------------------------------------------------------- experiment


def cmd_experiment(args: argparse.Namespace) -> int:
    from tribots.experiments import run_paper

    only = [k.strip() for k in args.only.split(",")] if args.only else None
    try:
        summary = run_paper(args.out, quick=args.quick, seed=args.seed, jobs=args.jobs,
                            only=only)
    except ValueError as e:
        raise UsageError(str(e)) from None
    lines = [f"wrote {args.out}/results.md, learning curves (.csv, .png) and policies"]
    for e in summary["experiments"]:
        f = e["final"]
        lines.append(
            f"  {e['key']:<20} intercept {_pct(f['intercept'])} (paper "
            f"{_pct(e['paper']['intercept'])}), contact {_pct(f['contact'])}, mean time "
            f"{_fmt_time(f['mean_time'] if f['mean_time'] is not None else math.nan)}"
        )
    lines.append(f"in {summary['seconds']:.0f} s")
    _emit(args, summary, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- run


def cmd_run(args: argparse.Namespace) -> int:
    from sim import Episode, make_cases
    from sim.state import BSPEED, BX, BY, RVX, RVY

    policy, trained_on = _load_policy(args.policy)
    preset = _preset(args.preset or trained_on or "lattice")
    if args.episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {args.episodes}")
    cases = make_cases(preset, args.episodes, args.seed)
    episodes = []
    lines = [f"policy {policy.name} against the simulator, preset {preset.name}"]
    for i, start in enumerate(cases):
        ep = Episode(preset, start)
        policy.reset(preset, 1)
        active = np.ones(1, dtype=bool)
        while not ep.done:
            acc = policy.act(ep.observe()[None, :], active, ep.cycle)
            ep.step(float(acc[0, 0]), float(acc[0, 1]))
        end = ep.state
        rel = math.hypot(
            end[BSPEED] * end[8] - end[RVX], end[BSPEED] * end[9] - end[RVY]
        )
        rec = {
            "episode": i,
            "ball_distance": float(math.hypot(start[BX], start[BY])),
            "ball_speed": float(start[BSPEED]),
            "robot_speed": float(math.hypot(start[RVX], start[RVY])),
            "outcome": ep.outcome,
            "time": ep.time,
            "relative_speed_at_end": rel,
        }
        episodes.append(rec)
        lines.append(
            f"  episode {i}: ball {rec['ball_distance']:.2f} m away at {rec['ball_speed']:.2f} m/s,"
            f" robot moving {rec['robot_speed']:.2f} m/s -> {rec['outcome']} after"
            f" {rec['time']:.2f} s (relative speed {rel:.2f} m/s)"
        )
    n_int = sum(e["outcome"] == "intercept" for e in episodes)
    n_con = sum(e["outcome"] in ("intercept", "contact") for e in episodes)
    lines.append(f"{n_int}/{len(episodes)} intercepted, {n_con}/{len(episodes)} touched the ball")
    data = {
        "policy": policy.name,
        "preset": preset.name,
        "seed": args.seed,
        "episodes": episodes,
        "intercepts": n_int,
        "contacts": n_con,
    }
    _emit(args, data, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- bench


def cmd_bench(args: argparse.Namespace) -> int:
    result = BENCHES[args.target]()
    result = {"bench": args.target, **result}
    text = "\n".join(f"{k}: {_fmt_value(v)}" for k, v in result.items())
    _emit(args, result, text)
    return 0


def _fmt_value(v: object) -> str:
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.4g}"
    return str(v)


def _bench_sim() -> dict:
    from sim.bench import bench_sim

    return bench_sim()


def _bench_train() -> dict:
    from tribots.bench import bench_train

    return bench_train()


BENCHES: dict[str, Callable[[], dict]] = {"sim": _bench_sim, "train": _bench_train}


# ---------------------------------------------------------------- presets


def cmd_presets(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from sim import PRESETS

    rows = [asdict(p) for p in PRESETS.values()]
    lines = ["preset    r_max  wedge   ball<=   robot<=  cmd delay  obs delay"]
    for p in PRESETS.values():
        lines.append(
            f"{p.name:<9} {p.r_max:4.1f} m  ±{math.degrees(p.half_angle):2.0f}°  "
            f"{p.vb_max:3.1f} m/s  {p.v_max:3.1f} m/s  "
            f"{40 * p.command_delay_cycles:4d} ms   {40 * p.observation_delay_cycles:4d} ms"
        )
    _emit(args, {"presets": rows}, "\n".join(lines))
    return 0


# ---------------------------------------------------------------- wiring


def _load_policy(spec: str):
    from tribots.policyload import PolicyFileError, PolicyNotFound, load_policy

    try:
        return load_policy(spec)
    except (PolicyNotFound, PolicyFileError) as e:
        raise UsageError(str(e)) from None


def _preset(name: str):
    from sim import get_preset

    try:
        return get_preset(name)
    except ValueError as e:
        raise UsageError(str(e)) from None


def build_parser() -> argparse.ArgumentParser:
    from sim import PRESETS
    from sim.cases import DEFAULT_TEST_SEED
    from tribots import __version__

    parser = argparse.ArgumentParser(
        prog="tribots",
        description="Tribots: behaviour-based controller for a holonomic RoboCup robot, "
        "with a ball intercept learned by Q-learning in simulation.",
    )
    parser.add_argument("--version", action="version", version=f"tribots {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    presets = ", ".join(PRESETS)

    def add(name: str, help_: str, fn: Callable[[argparse.Namespace], int]):
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        p.set_defaults(fn=fn)
        return p

    p = add("run", "run the controller against the simulator and report each episode", cmd_run)
    p.add_argument("--policy", default="catch", help="policy name or file (default: catch)")
    p.add_argument("--preset", help=f"one of {presets} (default: the policy's, else lattice)")
    p.add_argument("--episodes", type=int, default=5, help="number of episodes (default: 5)")
    p.add_argument("--seed", type=int, default=1, help="seed of the episodes (default: 1)")

    p = add("eval", "score a policy on the seeded test set of a preset", cmd_eval)
    p.add_argument("--policy", required=True, help="policy name (naive, catch) or policy file")
    p.add_argument("--preset", help=f"one of {presets} (default: the policy's, else lattice)")
    p.add_argument("--cases", type=int, default=50_000, help="test cases (default: 50000)")
    p.add_argument(
        "--seed",
        type=int,
        default=DEFAULT_TEST_SEED,
        help=f"seed of the test set (default: {DEFAULT_TEST_SEED}, the standard test set)",
    )

    p = add("train", "learn an intercept policy by Q-learning in simulation", cmd_train)
    p.add_argument("--preset", default="lattice", help=f"one of {presets} (default: lattice)")
    p.add_argument("--steps", type=int, default=10_000_000, help="transitions (default: 1e7)")
    p.add_argument("--seed", type=int, default=1, help="seed of the training run (default: 1)")
    p.add_argument("--out", required=True, help="policy file to write")
    p.add_argument("--map", choices=["grid", "lattice"], help="approximator (default: grid on "
                   "the grid preset, else lattice)")
    p.add_argument("--mode", choices=["trajectory", "transition"], default="trajectory",
                   help="trajectories from random starts, or single transitions from map nodes")
    p.add_argument("--no-mirror", action="store_true", help="do not use the mirror symmetry")
    p.add_argument("--eval-every", type=int, help="score the greedy policy every N steps "
                   "(default: steps/10; 0: never)")
    p.add_argument("--eval-cases", type=int, default=10_000,
                   help="test cases per evaluation during training (default: 10000)")
    p.add_argument("--quiet", action="store_true", help="no progress line")

    p = add("experiment", "re-run the paper's experiments and write plots and a table",
            cmd_experiment)
    p.add_argument("which", choices=["paper"], help="the experiment set")
    p.add_argument("--out", default="experiments", help="output folder (default: experiments)")
    p.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    p.add_argument("--seed", type=int, default=1, help="training seed (default: 1)")
    p.add_argument("--jobs", type=int, help="experiments run at once (default: 2 or cores)")
    p.add_argument("--only", help="comma-separated experiment keys (default: all)")

    p = add("bench", "run a benchmark and print its figures", cmd_bench)
    p.add_argument("target", choices=sorted(BENCHES), help="what to measure")

    add("presets", "list the simulator presets of the reference model", cmd_presets)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.fn(args)
    except UsageError as e:
        print(f"tribots {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tribots {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. piped into head); nothing left to say
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
