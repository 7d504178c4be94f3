"""Q-learning of the intercept on the batch physics, in numba (paper §2.3, §4).

Two ways to make transitions, as in the paper:

* trajectory mode (§4.1): epsilon-greedy trajectories from random starts of the preset's
  distribution; a new start when a trajectory ends (touch, ball out of the working area, or
  a length cap);
* transition mode (§4.2): single transitions that start exactly at a map node (a lattice
  vertex or grid cell centre), robot facing the ball, with a random action.

Either way the update is Q-learning with the Kaczmarz step of :mod:`tribots.core.approx`, the
learning rate falling geometrically from ``alpha0`` to ``alpha1`` over the run. One call of
:func:`q_learn` runs a chunk of steps; the carried state (the current trajectory, numba's
random state) makes a run of chunks identical to one long call, so a seed names one result.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.physics import physics_step
from tribots.core.approx import features, kaczmarz_update, q_values
from tribots.core.mdp import (
    FAIL_VALUE,
    GAMMA,
    INTERCEPT_REWARD,
    N_ACTIONS,
    STATE_DIM,
    STEP_REWARD,
    action_acceleration,
    canonical_state,
    greedy_action,
    leaves_working_area,
    mirror_action,
    row_mdp_state,
)
from tribots.core.model import clip_acceleration, motion_step
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    INTERCEPT,
    OMEGA,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
)

TRAJECTORY = 0
TRANSITION = 1

# Indices of the statistics array a run fills.
ST_TRAJECTORIES = 0
ST_INTERCEPTS = 1
ST_CONTACTS = 2
ST_EXITS = 3
ST_CAPS = 4
ST_ABS_TD = 5
N_STATS = 6
CARRY_SIZE = 5
"""Entries of the carried trajectory state (see :func:`q_learn`)."""


class TrainConfig(NamedTuple):
    """Everything the kernel needs besides the map: numbers only, so numba can take it."""

    v_max: float
    r_min: float
    r_max: float
    half_angle: float
    vb_min: float
    vb_max: float
    dir_spread: float
    x_lo: float
    """Working area in the ball frame: the ball's x relative to the robot ..."""
    x_hi: float
    y_max: float
    """... and |y|; outside it a trajectory fails."""
    epsilon: float
    alpha0: float
    alpha1: float
    total_steps: int
    """Steps over which alpha falls from alpha0 to alpha1."""
    hold_steps: int
    """Physics steps an action is held (24 = 0.24 s)."""
    cmd_delay_steps: int
    """Physics steps before a new action replaces the previous one (delay preset: 12)."""
    obs_delay_steps: int
    """Age of the state a decision sees, in physics steps (delay preset: 4)."""
    mirror: int
    """1: the map covers y >= 0 only and mirrored states share it."""
    mode: int
    max_actions: int
    """Trajectory length cap in actions (trajectory mode)."""
    compensate: int = 0
    """1: decide on the state predicted, with the model, to the time the action takes effect
    (latency compensation; trajectory mode). Without delays it changes nothing."""
    restart: float = 0.0
    """Share of trajectories that start from a state an earlier trajectory visited near the
    ball (trajectory mode), so the final approach, where the intercept is decided, is
    trained far more often than random starts reach it. 0: every start is random."""
    near: float = 1.0
    """Ball distance (m) within which a visited state may be kept for restarts."""
    keep: float = 0.05
    """Chance that a visited state near the ball is kept (a sparse, fresh sample)."""


@njit(cache=True)
def seed_kernel_rng(seed: int) -> None:
    """Seed numba's generator (separate from numpy's) for a reproducible run."""
    np.random.seed(seed)


@njit(cache=True)
def sample_start(cfg: TrainConfig, row: np.ndarray) -> None:
    """Draw an initial state of the preset's test distribution (see ``sim.cases``)."""
    r = math.sqrt(np.random.uniform(cfg.r_min**2, cfg.r_max**2))
    phi = np.random.uniform(-cfg.half_angle, cfg.half_angle)
    speed = np.random.uniform(cfg.vb_min, cfg.vb_max)
    bdir = phi + math.pi + np.random.uniform(-cfg.dir_spread, cfg.dir_spread)
    vr = cfg.v_max * math.sqrt(np.random.uniform(0.0, 1.0))
    va = np.random.uniform(-math.pi, math.pi)
    row[RX] = 0.0
    row[RY] = 0.0
    row[RVX] = vr * math.cos(va)
    row[RVY] = vr * math.sin(va)
    row[HEADING] = phi
    row[OMEGA] = 0.0
    row[BX] = r * math.cos(phi)
    row[BY] = r * math.sin(phi)
    row[BUX] = math.cos(bdir)
    row[BUY] = math.sin(bdir)
    row[BSPEED] = speed


@njit(cache=True)
def state_row_from_mdp(x: np.ndarray, row: np.ndarray) -> None:
    """A world state whose MDP state is ``x``: the ball frame is the world frame, robot at the
    origin facing the ball with zero turn rate."""
    row[RX] = 0.0
    row[RY] = 0.0
    row[RVX] = x[2]
    row[RVY] = x[3]
    row[HEADING] = math.atan2(x[1], x[0])
    row[OMEGA] = 0.0
    row[BX] = x[0]
    row[BY] = x[1]
    row[BUX] = 1.0
    row[BUY] = 0.0
    row[BSPEED] = max(0.0, x[4])


@njit(cache=True)
def run_action(
    row: np.ndarray,
    obs: np.ndarray,
    acc_prev_x: float,
    acc_prev_y: float,
    acc_x: float,
    acc_y: float,
    cfg: TrainConfig,
) -> int:
    """Hold one action for ``hold_steps`` physics steps; return the outcome code.

    The previous action acts for the first ``cmd_delay_steps``; ``obs`` receives the state
    ``obs_delay_steps`` before the end, which is what the next decision sees.
    """
    obs_at = cfg.hold_steps - cfg.obs_delay_steps
    if obs_at == 0:
        obs[:] = row
    for j in range(cfg.hold_steps):
        if j < cfg.cmd_delay_steps:
            o = physics_step(row, acc_prev_x, acc_prev_y, cfg.v_max)
        else:
            o = physics_step(row, acc_x, acc_y, cfg.v_max)
        if o != RUNNING:
            return o
        if j + 1 == obs_at:
            obs[:] = row
    return RUNNING


@njit(cache=True)
def predicted_mdp_state(
    obs: np.ndarray,
    pred: np.ndarray,
    acc_x: float,
    acc_y: float,
    n_steps: int,
    v_max: float,
    x: np.ndarray,
) -> None:
    """MDP state of ``obs`` run ``n_steps`` physics steps ahead under a known acceleration.

    With delays, everything between the observation and the moment a new action takes effect
    is already decided (the previous action acts); predicting through it turns the delayed
    task back into the undelayed MDP.
    """
    pred[:] = obs
    for _ in range(n_steps):
        motion_step(pred, acc_x, acc_y, v_max)
    row_mdp_state(pred, x)


@njit(cache=True)
def q_learn(
    kind: int,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    cfg: TrainConfig,
    n_steps: int,
    step0: int,
    row: np.ndarray,
    obs: np.ndarray,
    carry: np.ndarray,
    stats: np.ndarray,
    pool: np.ndarray,
) -> None:
    """Run ``n_steps`` Q-learning steps (transitions), numbered from ``step0``.

    ``row``/``obs`` are the true and the observed state of the current trajectory and
    ``carry`` = (previous acceleration x, y, actions so far, started flag, states kept);
    ``pool[P, 2 * STATE_SIZE + 2]`` holds the kept states for restarts (true row, observed
    row, previous acceleration); all persist between calls. ``stats`` accumulates the
    counters named ``ST_*``.
    """
    m = STATE_DIM + 1
    idx = np.empty(m, dtype=np.int64)
    w = np.empty(m, dtype=np.float64)
    idx2 = np.empty(m, dtype=np.int64)
    w2 = np.empty(m, dtype=np.float64)
    x = np.empty(STATE_DIM)
    q = np.empty(N_ACTIONS)
    pred = np.empty(obs.shape[0])
    lead = cfg.cmd_delay_steps + cfg.obs_delay_steps if cfg.compensate == 1 else 0
    n_rows = W.shape[0]
    n_pool = pool.shape[0]
    n_row = row.shape[0]
    dim = counts.shape[0]
    log_ratio = math.log(cfg.alpha1 / cfg.alpha0)
    have_next = False
    next_mirrored = False
    k2 = 0
    for t in range(step0, step0 + n_steps):
        alpha = cfg.alpha0 * math.exp(log_ratio * min(1.0, t / max(1, cfg.total_steps)))
        if cfg.mode == TRANSITION:
            # a node of the map, decoded from a random row index
            r = np.random.randint(0, n_rows)
            for d in range(dim):
                i = (r // strides[d]) % (counts[d] - (1 if kind == 0 else 0))
                if kind == 0:
                    x[d] = 0.5 * (knots[d, i] + knots[d, i + 1])
                else:
                    x[d] = knots[d, i]
            state_row_from_mdp(x, row)
            obs[:] = row
            a_c = np.random.randint(0, N_ACTIONS)
            prev = np.random.randint(0, N_ACTIONS) if cfg.cmd_delay_steps > 0 else a_c
            pax, pay = action_acceleration(prev, 1.0, 0.0)
            mirrored = False
            if cfg.mirror == 1:
                mirrored = canonical_state(x)
            k = features(kind, x, knots, counts, strides, idx, w)
        else:
            if carry[3] == 0.0:
                carry[0] = 0.0
                carry[1] = 0.0
                if cfg.restart > 0.0 and carry[4] > 0.0 and np.random.random() < cfg.restart:
                    j = np.random.randint(0, int(min(carry[4], n_pool)))
                    row[:] = pool[j, :n_row]
                    obs[:] = pool[j, n_row : 2 * n_row]
                    carry[0] = pool[j, 2 * n_row]
                    carry[1] = pool[j, 2 * n_row + 1]
                    carry[2] = 0.5  # under way: the first decision predicts the whole lead
                else:
                    sample_start(cfg, row)
                    obs[:] = row
                    carry[2] = 0.0
                carry[3] = 1.0
                stats[ST_TRAJECTORIES] += 1
            if have_next:
                # the successor's features, computed for the last target, are this state's
                mirrored = next_mirrored
                k = k2
                idx, idx2 = idx2, idx
                w, w2 = w2, w
            else:
                if lead > 0:
                    # the first decision sees the initial state itself, not an old one
                    n_pred = lead if carry[2] > 0.0 else cfg.cmd_delay_steps
                    predicted_mdp_state(obs, pred, carry[0], carry[1], n_pred, cfg.v_max, x)
                else:
                    row_mdp_state(obs, x)
                mirrored = False
                if cfg.mirror == 1:
                    mirrored = canonical_state(x)
                k = features(kind, x, knots, counts, strides, idx, w)
            if np.random.random() < cfg.epsilon:
                a_c = np.random.randint(0, N_ACTIONS)
            else:
                q_values(W, idx, w, k, q)
                a_c = greedy_action(q)
            pax = carry[0]
            pay = carry[1]
        a = mirror_action(a_c) if mirrored else a_c
        ax, ay = action_acceleration(a, obs[BUX], obs[BUY])
        ax, ay = clip_acceleration(ax, ay)
        outcome = run_action(row, obs, pax, pay, ax, ay, cfg)
        done = True
        if outcome == INTERCEPT:
            target = STEP_REWARD + INTERCEPT_REWARD
            stats[ST_INTERCEPTS] += 1
        elif outcome != RUNNING:
            target = FAIL_VALUE
            stats[ST_CONTACTS] += 1
        else:
            if lead > 0 and cfg.mode == TRAJECTORY:
                predicted_mdp_state(obs, pred, ax, ay, lead, cfg.v_max, x)
            else:
                row_mdp_state(obs, x)
            if leaves_working_area(x, cfg.x_lo, cfg.x_hi, cfg.y_max):
                target = FAIL_VALUE
                stats[ST_EXITS] += 1
            else:
                next_mirrored = False
                if cfg.mirror == 1:
                    next_mirrored = canonical_state(x)
                if (
                    cfg.restart > 0.0
                    and n_pool > 0
                    and x[0] * x[0] + x[1] * x[1] < cfg.near * cfg.near
                    and np.random.random() < cfg.keep
                ):
                    kept = int(carry[4])
                    j = kept if kept < n_pool else np.random.randint(0, n_pool)
                    pool[j, :n_row] = row
                    pool[j, n_row : 2 * n_row] = obs
                    pool[j, 2 * n_row] = ax
                    pool[j, 2 * n_row + 1] = ay
                    carry[4] += 1.0
                k2 = features(kind, x, knots, counts, strides, idx2, w2)
                q_values(W, idx2, w2, k2, q)
                target = STEP_REWARD + GAMMA * q[greedy_action(q)]
                done = False
        before = kaczmarz_update(W, idx, w, k, a_c, target, alpha)
        stats[ST_ABS_TD] += abs(target - before)
        have_next = False
        if cfg.mode == TRAJECTORY:
            carry[0] = ax
            carry[1] = ay
            carry[2] += 1.0
            if not done and carry[2] >= cfg.max_actions:
                stats[ST_CAPS] += 1
                done = True
            if done:
                carry[3] = 0.0
            else:
                have_next = True
