"""Scoring a policy on a seeded test set: intercept rate, contact rate, time to intercept.

Rates come with Wilson 95% intervals, the mean time with a normal 95% interval; the
definitions are the spec's, so a figure here means the same as one in the paper's tables.
"""

import math
import time
from dataclasses import asdict, dataclass, fields

import numpy as np

from sim.batch import BatchSim
from sim.cases import DEFAULT_TEST_SEED, make_cases
from sim.policies import Policy
from sim.presets import Preset
from tribots.core.state import CONTACT, INTERCEPT, TIMEOUT

Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (robust near 0 and 1)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def mean_interval(x: np.ndarray, z: float = Z95) -> tuple[float, float, float]:
    """Mean of ``x`` with a normal-approximation 95% interval (NaNs when empty)."""
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if x.size == 1:
        return (m, m, m)
    half = z * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (m, m - half, m + half)


@dataclass
class OutcomeFigures:
    """The spec's figures of a set of episodes (:func:`outcome_figures`): what every score
    record holds, whoever played the episodes."""

    intercept: float
    intercept_ci95: tuple[float, float]
    contact: float
    """Share of episodes with any touch (intercepts included), the paper's contact criterion."""
    contact_ci95: tuple[float, float]
    mean_time: float
    """Mean time to intercept over the intercepted episodes (s)."""
    mean_time_ci95: tuple[float, float]
    intercepts: int
    bumps: int
    """Touches that were not intercepts."""
    timeouts: int

    def ordered_dict(self, before: tuple[str, ...], after: tuple[str, ...]) -> dict:
        """The record as a dict: the fields ``before``, the figures, the fields ``after``
        (the order the ``--json`` outputs have always had)."""
        d = asdict(self)
        keys = (*before, *FIGURE_KEYS, *after)
        return {k: d[k] for k in keys}


def outcome_figures(
    n: int, intercepts: int, bumps: int, timeouts: int, intercept_times: np.ndarray
) -> dict:
    """The spec's figures of ``n`` episodes: rates with Wilson intervals, the mean time to
    intercept with a normal interval, and the counts. One definition for every scorer (batch
    policies, behaviour trees, runs over the link), so their figures compare."""
    m, lo, hi = mean_interval(np.asarray(intercept_times, dtype=np.float64))
    return {
        "intercept": intercepts / n,
        "intercept_ci95": wilson_interval(intercepts, n),
        "contact": (intercepts + bumps) / n,
        "contact_ci95": wilson_interval(intercepts + bumps, n),
        "mean_time": m,
        "mean_time_ci95": (lo, hi),
        "intercepts": intercepts,
        "bumps": bumps,
        "timeouts": timeouts,
    }


FIGURE_KEYS = tuple(f.name for f in fields(OutcomeFigures))
"""The names of the figures, in the order the records print them."""


@dataclass
class Score(OutcomeFigures):
    """The result of scoring one policy on one test set."""

    policy: str
    preset: str
    cases: int
    seed: int
    seconds: float
    """Wall time of the scoring run (s)."""

    def to_dict(self) -> dict:
        return self.ordered_dict(("policy", "preset", "cases", "seed"), ("seconds",))


def run_policy(policy: Policy, preset: Preset, initial_states: np.ndarray) -> BatchSim:
    """Run ``policy`` on every initial state until each episode ends; return the finished sim."""
    sim = BatchSim(preset, initial_states)
    policy.reset(preset, sim.n)
    while not sim.done:
        active = sim.active
        acc = policy.act(sim.observe(), active, sim.cycle)
        sim.step(acc)
    return sim


def score_policy(
    policy: Policy, preset: Preset, cases: int = 50_000, seed: int = DEFAULT_TEST_SEED
) -> Score:
    """Score ``policy`` on ``cases`` test cases of ``preset`` drawn with ``seed``."""
    if cases <= 0:
        raise ValueError(f"number of cases must be positive, got {cases}")
    t0 = time.perf_counter()
    sim = run_policy(policy, preset, make_cases(preset, cases, seed))
    seconds = time.perf_counter() - t0
    n = sim.n
    figures = outcome_figures(
        n,
        int(np.count_nonzero(sim.outcome == INTERCEPT)),
        int(np.count_nonzero(sim.outcome == CONTACT)),
        int(np.count_nonzero(sim.outcome == TIMEOUT)),
        sim.end_time()[sim.outcome == INTERCEPT],
    )
    return Score(
        policy=policy.name,
        preset=preset.name,
        cases=n,
        seed=seed,
        **figures,
        seconds=seconds,
    )
