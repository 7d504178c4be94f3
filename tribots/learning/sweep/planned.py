"""A sweep's policies scored again while planning ``K`` actions ahead on the model
(``tribots sweep --lookahead K``), so that the planned figures are means over the training
seeds as the greedy ones are.

A planned score is kept in the run's record (``intercept_k3``, ``contact_k3``,
``mean_time_k3`` and the whole score under ``lookahead``); a record that has it is not scored
again, so adding ``--lookahead`` to a finished sweep scores its policies without training
them again.
"""

import tempfile
from dataclasses import dataclass
from pathlib import Path

from sim.presets import get_preset
from sim.scoring import score_policy
from tribots.core.policyfile import load_policy_file
from tribots.core.report import finite
from tribots.learning.sweep.grid import Run, SweepError

PLANNED_FIGURES = ("intercept", "contact", "mean_time")
"""The figures of a score that a sweep reports over seeds for each depth."""


def figure_name(figure: str, k: int) -> str:
    """The name of a planned figure in records, the CSV and the summary: ``intercept_k3``."""
    return f"{figure}_k{k}"


def parse_depths(text: str) -> list[int]:
    """``3`` or ``3,4``: the depths to score at, each 1..MAX_LOOKAHEAD, in the order given."""
    from tribots.core.planner import MAX_LOOKAHEAD

    depths: list[int] = []
    for item in text.split(","):
        try:
            k = int(item)
        except ValueError:
            raise SweepError(f"--lookahead: {item!r} is not a depth (1..{MAX_LOOKAHEAD})") from None
        if not 1 <= k <= MAX_LOOKAHEAD:
            raise SweepError(f"--lookahead: depth {k} is not in 1..{MAX_LOOKAHEAD}")
        if k in depths:
            raise SweepError(f"--lookahead: depth {k} given twice")
        depths.append(k)
    return depths


def planned_figures(depths: list[int]) -> tuple[str, ...]:
    return tuple(figure_name(f, k) for k in depths for f in PLANNED_FIGURES)


@dataclass(frozen=True)
class PlannedScore:
    """One run's policy to be scored at one depth; carries the policy's bytes so that it can
    execute where the sweep's folder is not (a Ray worker)."""

    run: Run
    lookahead: int
    policy: bytes


@dataclass
class PlannedOutput:
    run: Run
    lookahead: int
    score: dict


def has_planned(record: dict, k: int) -> bool:
    return str(k) in record.get("lookahead", {})


def score_planned(job: PlannedScore) -> PlannedOutput:
    """Score the policy planning ``job.lookahead`` actions ahead on the run's own test set,
    as ``tribots eval --policy FILE --lookahead K --cases N --seed S`` does."""
    from tribots.learning.batch_policy import LearnedPolicy

    with tempfile.TemporaryDirectory(prefix="tribots-sweep-") as tmp:
        path = Path(tmp) / "run.policy"
        path.write_bytes(job.policy)
        pf = load_policy_file(path)
    run = job.run
    name = f"{run.experiment}-seed{run.seed}-k{job.lookahead}"
    policy = LearnedPolicy.from_file(pf, name=name, lookahead=job.lookahead)
    preset = get_preset(str(run.param_dict["preset"]))
    score = score_policy(policy, preset, run.cases, run.test_seed)
    return PlannedOutput(run, job.lookahead, finite(score.to_dict()))


def with_planned(record: dict, k: int, score: dict) -> dict:
    """The record with the depth-``k`` score added (the figures flat, the score whole)."""
    record = {**record, "lookahead": {**record.get("lookahead", {}), str(k): score}}
    for f in PLANNED_FIGURES:
        record[figure_name(f, k)] = score[f]
    return record


def warm_up_planned(jobs: list[PlannedScore]) -> None:
    """Load (or compile) the planner's kernels once per depth before workers start."""
    seen: set[int] = set()
    for job in jobs:
        if job.lookahead not in seen:
            seen.add(job.lookahead)
            one_case = Run(job.run.experiment, job.run.params, job.run.seed, 1, job.run.test_seed)
            score_planned(PlannedScore(one_case, job.lookahead, job.policy))
