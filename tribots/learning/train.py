"""Training runs: a map over a preset's working area, Q-learning in chunks, periodic scoring.

``train`` is what ``tribots train`` and the paper's experiments call. It runs the numba
kernel of :mod:`tribots.learning.qlearn` chunk by chunk, scores the greedy policy on the test set
between chunks (the learning curve) and reports progress.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.cases import DEFAULT_TEST_SEED
from sim.presets import Preset
from sim.scoring import Score, score_policy
from tribots.core.approx import GRID, LATTICE, FunctionMap
from tribots.core.constants import ACTION_CYCLES, CYCLE_STEPS
from tribots.core.mdp import N_ACTIONS
from tribots.core.progress import progress_text
from tribots.core.state import STATE_SIZE
from tribots.learning.batch_policy import LearnedPolicy
from tribots.learning.qlearn import (
    CARRY_SIZE,
    N_STATS,
    ST_CAPS,
    ST_CONTACTS,
    ST_EXITS,
    ST_INTERCEPTS,
    ST_TRAJECTORIES,
    TRAJECTORY,
    TRANSITION,
    TrainConfig,
    q_learn,
    seed_kernel_rng,
)

POOL_SIZE = 50_000
"""Visited states kept for restarts (``restart`` > 0): about 10 MB."""
KINDS = {"grid": GRID, "lattice": LATTICE}
MODES = {"trajectory": TRAJECTORY, "transition": TRANSITION}


@dataclass(frozen=True)
class MapSpec:
    """Shape of a Q-function map over the 5-D MDP state (x, y, vx, vy, ball speed)."""

    kind: str
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    sizes: tuple[int, ...]
    """Cells per dimension (grid) or points per dimension (lattice)."""
    mirror: bool = True
    """Cover y >= 0 only and use the task's mirror symmetry for y < 0."""
    knots: tuple[tuple[float, ...], ...] | None = None
    """Explicit sorted knots per dimension (non-uniform); None: ``sizes`` evenly spaced knots
    from ``lo`` to ``hi``. With knots, ``lo``, ``hi`` and ``sizes`` must agree with them."""

    def __post_init__(self) -> None:
        if self.knots is None:
            return
        if len(self.knots) != len(self.sizes):
            raise ValueError("need one knot list per dimension")
        for d, k in enumerate(self.knots):
            n = len(k) - (1 if self.kind == "grid" else 0)
            if n != self.sizes[d] or k[0] != self.lo[d] or k[-1] != self.hi[d]:
                raise ValueError(f"knots of dimension {d} disagree with lo, hi or sizes")

    def build(self) -> FunctionMap:
        if self.knots is not None:
            if self.kind not in KINDS:
                raise ValueError(f"unknown map kind {self.kind!r}; use grid or lattice")
            return FunctionMap.from_knots(
                KINDS[self.kind], [np.array(k) for k in self.knots], N_ACTIONS
            )
        if self.kind == "grid":
            return FunctionMap.grid(self.lo, self.hi, self.sizes, N_ACTIONS)
        if self.kind == "lattice":
            return FunctionMap.lattice(self.lo, self.hi, self.sizes, N_ACTIONS)
        raise ValueError(f"unknown map kind {self.kind!r}; use grid or lattice")


def working_area(preset: Preset) -> tuple[float, float, float]:
    """(x_lo, x_hi, y_max) of the ball relative to the robot in the ball frame.

    A little larger than the area the test cases start in, so that a trajectory that begins at
    its edge is not failed at once; leaving it fails a training trajectory.
    """
    return (-(preset.r_max + 0.3), 1.0 if preset.r_max > 2 else 0.5, 0.6 * preset.r_max + 0.3)


def paper_map(preset: Preset, kind: str, mirror: bool = True) -> MapSpec:
    """The paper's resolutions: grid 15*15*10*10*10 cells, lattice 17*11*12*12*6 points."""
    x_lo, x_hi, y_max = working_area(preset)
    lo = (x_lo, 0.0 if mirror else -y_max, -preset.v_max, -preset.v_max, 0.0)
    hi = (x_hi, y_max, preset.v_max, preset.v_max, preset.vb_max)
    sizes = (15, 15, 10, 10, 10) if kind == "grid" else (17, 11, 12, 12, 6)
    return MapSpec(kind, lo, hi, sizes, mirror)


@dataclass
class TrainResult:
    qmap: FunctionMap
    spec: MapSpec
    steps: int
    seed: int
    curve: list[dict] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0
    compensate: bool = False

    def policy(self, name: str = "learned") -> LearnedPolicy:
        return LearnedPolicy(self.qmap, self.spec.mirror, name, self.compensate)


def make_config(
    preset: Preset,
    steps: int,
    mode: str,
    mirror: bool,
    epsilon: float = 0.2,
    alpha0: float = 0.4,
    alpha1: float = 0.01,
    max_actions: int = 20,
    compensate: bool = False,
    restart: float = 0.0,
    near: float = 1.0,
    keep: float = 0.05,
) -> TrainConfig:
    x_lo, x_hi, y_max = working_area(preset)
    return TrainConfig(
        v_max=preset.v_max,
        r_min=preset.r_min,
        r_max=preset.r_max,
        half_angle=preset.half_angle,
        vb_min=preset.ball_speed_min,
        vb_max=preset.vb_max,
        dir_spread=preset.ball_dir_spread,
        x_lo=x_lo,
        x_hi=x_hi,
        y_max=y_max,
        epsilon=epsilon,
        alpha0=alpha0,
        alpha1=alpha1,
        total_steps=int(steps),
        hold_steps=ACTION_CYCLES * CYCLE_STEPS,
        cmd_delay_steps=preset.command_delay_cycles * CYCLE_STEPS,
        obs_delay_steps=preset.observation_delay_cycles * CYCLE_STEPS,
        mirror=int(mirror),
        mode=MODES[mode],
        max_actions=int(max_actions),
        compensate=int(compensate),
        restart=float(restart),
        near=float(near),
        keep=float(keep),
    )


def train(
    preset: Preset,
    spec: MapSpec,
    steps: int,
    seed: int,
    mode: str = "trajectory",
    eval_every: int = 0,
    eval_cases: int = 10_000,
    eval_seed: int = DEFAULT_TEST_SEED,
    chunk: int = 250_000,
    progress: Callable[[str], None] | None = None,
    compensate: bool = False,
    **config: float,
) -> TrainResult:
    """Train a Q-function map on ``preset`` for ``steps`` transitions with ``seed``.

    With ``eval_every`` > 0 the greedy policy is scored on ``eval_cases`` test cases every
    that many steps and at the end; the scores form the learning curve. ``compensate`` trains
    (and scores) a policy that decides on the state predicted to when its action takes effect.
    """
    if steps <= 0:
        raise ValueError(f"steps must be positive, got {steps}")
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; use {' or '.join(MODES)}")
    qmap = spec.build()
    cfg = make_config(preset, steps, mode, spec.mirror, compensate=compensate, **config)
    seed_kernel_rng(seed)
    row = np.zeros(STATE_SIZE)
    obs = np.zeros(STATE_SIZE)
    carry = np.zeros(CARRY_SIZE)
    stats = np.zeros(N_STATS)
    pool = np.zeros((POOL_SIZE if cfg.restart > 0 else 0, 2 * STATE_SIZE + 2))
    result = TrainResult(qmap, spec, steps, seed, compensate=compensate)
    policy = result.policy()
    marks = set(range(eval_every, steps, eval_every)) if eval_every > 0 else set()
    if eval_every > 0:
        marks.add(steps)
    args = (qmap.kind, qmap.knots, qmap.counts, qmap.strides, qmap.W, cfg)
    q_learn(*args, 0, 0, row, obs, carry, stats, pool)  # compile or load the kernel before timing
    done = 0
    t_train = 0.0
    t0 = time.perf_counter()
    while done < steps:
        nxt = min(steps, done + chunk)
        upcoming = [m for m in marks if done < m <= nxt]
        if upcoming:
            nxt = min(upcoming)
        t1 = time.perf_counter()
        q_learn(*args, nxt - done, done, row, obs, carry, stats, pool)
        t_train += time.perf_counter() - t1
        done = nxt
        rate = done / t_train if t_train > 0 else math.nan
        line = (
            f"train: {progress_text(done, steps, time.perf_counter() - t0, 'steps')}, "
            f"{rate / 1e6:.2f} M steps/s"
        )
        if done in marks:
            s: Score = score_policy(policy, preset, eval_cases, eval_seed)
            result.curve.append(
                {
                    "steps": done,
                    "intercept": s.intercept,
                    "contact": s.contact,
                    "mean_time": s.mean_time,
                }
            )
            line += f", intercept {100 * s.intercept:.1f}%, contact {100 * s.contact:.1f}%"
        if progress is not None:
            progress(line)
    result.seconds = time.perf_counter() - t0
    result.stats = {
        "trajectories": int(stats[ST_TRAJECTORIES]),
        "intercepts": int(stats[ST_INTERCEPTS]),
        "touches": int(stats[ST_CONTACTS]),
        "exits": int(stats[ST_EXITS]),
        "capped": int(stats[ST_CAPS]),
        "transitions_per_s": steps / t_train if t_train > 0 else math.nan,
    }
    return result
