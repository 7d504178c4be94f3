"""``tribots eval``: score a policy on the seeded test set of a preset."""

import argparse
import sys

from tribots.cli.common import (
    EVAL_CASES_MAX,
    SEED_MAX,
    UsageError,
    add_command,
    bounded,
    emit,
    preset_arg,
    preset_names,
)
from tribots.cli.lookahead import add_lookahead, lookahead_arg
from tribots.core.report import pct, seconds


def register(sub: argparse._SubParsersAction) -> None:
    from sim.presets import DEFAULT_TEST_SEED

    p = add_command(sub, "eval", "score a policy on the seeded test set of a preset", run)
    p.add_argument(
        "--policy",
        required=True,
        help="policy name (naive, catch), policy file, or module:callable (from the 5-D "
        "observation of tribots/Intercept-v0 to an action index 0..7)",
    )
    p.add_argument(
        "--preset", help=f"one of {preset_names()} (default: the policy's, else lattice)"
    )
    p.add_argument(
        "--cases",
        type=bounded(int, 1, EVAL_CASES_MAX),
        default=50_000,
        help=f"test cases (default: 50000; at most {EVAL_CASES_MAX:,})",
    )
    p.add_argument(
        "--seed",
        type=bounded(int, 0, SEED_MAX),
        default=DEFAULT_TEST_SEED,
        help=f"seed of the test set (default: {DEFAULT_TEST_SEED}, the standard test set)",
    )
    add_lookahead(p, "a policy file")


def run(args: argparse.Namespace) -> int:
    from sim import score_policy
    from tribots.learning.policies import (
        ExternalPolicyError,
        PolicyFileError,
        PolicyNotFound,
        load_policy,
    )

    lookahead = lookahead_arg(args) or 0
    try:
        policy, trained_on = load_policy(args.policy, lookahead)
    except (PolicyNotFound, PolicyFileError, ValueError) as e:
        raise UsageError(str(e)) from None
    preset = preset_arg(args.preset or trained_on or "lattice")
    if trained_on and trained_on != preset.name:
        print(
            f"note: {args.policy} was trained on preset {trained_on}, scoring it on {preset.name}",
            file=sys.stderr,
        )
    try:
        s = score_policy(policy, preset, args.cases, args.seed)
    except ExternalPolicyError as e:
        raise UsageError(str(e)) from None
    lo, hi = s.intercept_ci95
    clo, chi = s.contact_ci95
    tlo, thi = s.mean_time_ci95
    text = (
        f"policy {s.policy} on preset {s.preset}: {s.cases} cases (seed {s.seed}), "
        f"scored in {s.seconds:.2f} s\n"
        f"  intercept  {pct(s.intercept)}  [{pct(lo)}, {pct(hi)}]  ({s.intercepts} cases)\n"
        f"  contact    {pct(s.contact)}  [{pct(clo)}, {pct(chi)}]  "
        f"({s.bumps} touches that were not intercepts)\n"
        f"  mean time to intercept  {seconds(s.mean_time)}  [{seconds(tlo)}, {seconds(thi)}]\n"
        f"  timeouts   {s.timeouts}"
    )
    emit(args, s.to_dict(), text)
    return 0
