"""``tribots scenario``: run a behaviour tree against the simulator, one episode at a time,
and set its figures beside the learned policy alone and ``catch`` alone.

A command of its own rather than an option of ``eval``: ``eval`` scores batch policies
(vectorised, 50,000 cases in seconds); a tree is ticked in Python per episode and per cycle,
takes a tree file rather than a policy, and reports which behaviours were in control.
"""

import argparse

from tribots.cli.common import (
    SCENARIO_CASES_MAX,
    SEED_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)
from tribots.cli.lookahead import add_lookahead, lookahead_arg
from tribots.core.progress import ProgressLine
from tribots.core.report import pct, seconds

ALONE = ("learned", "catch")


def register(sub: argparse._SubParsersAction) -> None:
    from sim.presets import DEFAULT_TEST_SEED

    p = add_command(
        sub,
        "scenario",
        "tick a behaviour tree against the simulator (true world state) on test cases; "
        "compare with the learned policy alone and catch alone",
        run,
    )
    p.add_argument("--config", help="tree file (default: the tree shipped with tribots)")
    p.add_argument(
        "--preset", default="lattice", help=f"one of {preset_names()} (default: lattice)"
    )
    p.add_argument(
        "--cases",
        type=bounded(int, 1, SCENARIO_CASES_MAX),
        default=1000,
        help=f"test cases (default: 1000; at most {SCENARIO_CASES_MAX:,})",
    )
    p.add_argument(
        "--seed",
        type=bounded(int, 0, SEED_MAX),
        default=DEFAULT_TEST_SEED,
        help=f"test-set seed (default: {DEFAULT_TEST_SEED})",
    )
    p.add_argument(
        "--compare",
        default=",".join(ALONE),
        help="what to run beside the tree on the same cases: 'learned' (the tree's first "
        "learned policy, played everywhere), 'catch', both (default: learned,catch) or 'none'",
    )
    p.add_argument("--policy", help="policy file for 'learned alone' (default: the tree's)")
    add_lookahead(p, "'learned alone' and the tree's learned_intercept (unless its table sets it)")
    p.add_argument(
        "--world",
        choices=["truth", "estimate", "both"],
        default="truth",
        help="what the behaviours see: the true state, the world model's estimate from the "
        "simulator's sensor frames, or both side by side (default: truth)",
    )
    p.add_argument(
        "--clean",
        action="store_true",
        help="noise-free sensor frames for the estimate (default: the noisy sensors)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from behaviours.config import ConfigError, load_config
    from behaviours.learned import LearnedIntercept
    from behaviours.trees import catch_alone, learned_alone, preset_defaults
    from tribots.core.policyfile import PolicyFileError
    from tribots.evaluation.scenario import run_scenarios

    preset = preset_arg(args.preset)
    lookahead = lookahead_arg(args)
    compare = [] if args.compare == "none" else [c for c in args.compare.split(",") if c]
    bad = [c for c in compare if c not in ALONE]
    if bad:
        raise UsageError(f"--compare: unknown {bad[0]!r}; use learned, catch, both or none")
    notes: list[str] = []
    d = preset_defaults(preset)
    if lookahead is not None:
        d["lookahead"] = lookahead
    try:
        cfg = load_config(args.config)
        probe = cfg.build(d)
    except ConfigError as e:
        raise UsageError(str(e)) from None
    progress = None if args.quiet else ProgressLine()
    from tribots.evaluation.scenario import EstimateSource, TruthSource

    sources = {"truth": ["truth"], "estimate": ["estimate"], "both": ["truth", "estimate"]}
    tree_name = "tree " + (cfg.source if args.config else "(default)")
    policy = None
    if "learned" in compare:
        policy = args.policy
        if policy is None:
            policy = next(
                (b.policy_path for b in probe.walk() if isinstance(b, LearnedIntercept)), None
            )
        if policy is None:
            notes.append("no learned alone: the tree has no learned_intercept (give --policy)")
        else:
            try:
                learned_alone(policy, lookahead=lookahead or 0, v_max=preset.v_max)
            except (PolicyFileError, ValueError) as e:
                raise UsageError(str(e)) from None
    results = []
    k = lookahead or 0
    alone = "learned alone" + (f" (lookahead {k})" if k else "")
    for world in sources[args.world]:
        if world == "estimate":
            source = lambda: EstimateSource(noisy=not args.clean, seed=args.seed)  # noqa: E731
        else:
            source = TruthSource
        runs = [(tree_name, lambda: cfg.build(d))]
        if policy is not None:
            runs.append((alone, lambda: learned_alone(policy, lookahead=k, v_max=preset.v_max)))
        if "catch" in compare:
            runs.append(("catch alone", lambda: catch_alone(preset)))
        for name, make in runs:
            label = f"{name} [{world}]" if args.world == "both" else name
            results.append(
                run_scenarios(
                    make,
                    preset,
                    args.cases,
                    args.seed,
                    source=source,
                    name=label,
                    progress=progress,
                )
            )
    if progress is not None:
        progress.end()
    w = max(len(r.tree) for r in results)
    noise = "clean" if args.clean else "noisy"
    world = {
        "truth": "the true state",
        "estimate": f"world-model estimate ({noise} sensors)",
        "both": f"true state and world-model estimate ({noise} sensors)",
    }[args.world]
    lines = [f"scenario: {args.cases} test cases of {preset.name} (seed {args.seed}), {world}"]
    lines.append(f"  {'':<{w}}  {'intercept':<24}{'contact':<24}mean time   s/episode")
    for r in results:
        lines.append(
            f"  {r.tree:<{w}}  {_rate(r.intercept, r.intercept_ci95):<24}"
            f"{_rate(r.contact, r.contact_ci95):<24}{seconds(r.mean_time):<12}"
            f"{r.seconds / r.cases:.3f}"
        )
    use = ", ".join(f"{k} {pct(v)}" for k, v in results[0].usage.items())
    lines.append(f"  {results[0].tree}: in control (share of ticks): {use}")
    lines.append(f"  {results[0].tree}: {results[0].switches_per_episode:.2f} switches per episode")
    lines += [f"  note: {n}" for n in notes]
    data = {
        "preset": preset.name,
        "cases": args.cases,
        "seed": args.seed,
        "world": args.world,
        "noisy": not args.clean,
        "runs": [r.to_dict() for r in results],
        "notes": notes,
    }
    emit(args, data, "\n".join(lines))
    return 0


def _rate(x: float, ci: tuple[float, float]) -> str:
    return f"{pct(x)} [{pct(ci[0])}, {pct(ci[1])}]"
