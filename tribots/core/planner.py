"""Planning at decision time: look ``depth`` actions ahead on the reference model, the learned
Q-function at the leaves.

A greedy learned policy trusts its map for the next 0.24 s; near contact the map is too coarse
for that. The planner rolls every sequence of ``depth`` actions out on the very physics the
simulator runs (:func:`tribots.core.model.motion`, :func:`tribots.core.model.clip_acceleration`
and :func:`tribots.core.contact.touch_outcome`, each action held ``HOLD_STEPS`` physics steps)
and scores it with the MDP of training (:mod:`tribots.core.mdp`): ``STEP_REWARD`` per action,
``STEP_REWARD + INTERCEPT_REWARD`` for the action that intercepts, ``FAIL_VALUE`` for one that
bumps the ball or leaves the working area, discount ``GAMMA`` per action, and
``GAMMA ** depth * max_a Q(leaf)`` after the last (the map evaluated as ``greedy_actions``
evaluates it, mirror symmetry included). It returns the first action of the best sequence.

Ties break as :func:`tribots.core.mdp.greedy_action` breaks them: to the lowest action index in
the canonical (mirrored into y >= 0) frame, so depth 0 is the greedy policy exactly. A sequence
that ended needs no deeper search; and once an action intercepts at once, its siblings are not
searched when no other value can beat it (``q_max`` bounds every leaf value).

The search is an explicit depth-first stack (no recursion, nothing allocated per decision):
``8 + 64 + ... + 8 ** depth`` rollouts of 24 physics steps, about 14,000 steps at depth 3. The
leaves, seven in eight of them, skip the heading while the ball is out of reach
(:func:`rollout_out_of_reach`): the same plan at about half the time.
"""

import math

import numpy as np
from numba import njit

from tribots.core.approx import FunctionMap, features, q_values
from tribots.core.constants import ACTION_CYCLES, CYCLE_STEPS, MAX_LOOKAHEAD, PHYSICS_DT
from tribots.core.contact import out_of_reach, touch_outcome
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
from tribots.core.model import ball_roll_step, clip_acceleration, motion, robot_velocity_step
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    CONTACT,
    HEADING,
    INTERCEPT,
    OMEGA,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)

__all__ = [
    "HOLD_STEPS",
    "MAX_LOOKAHEAD",
    "Planner",
    "check_lookahead",
    "plan_row",
    "planned_actions",
    "rollout_action",
    "rollout_out_of_reach",
    "working_area_of",
]

HOLD_STEPS = ACTION_CYCLES * CYCLE_STEPS
"""Physics steps an action is held (24 = 0.24 s), as in training."""
INTERCEPT_VALUE = STEP_REWARD + INTERCEPT_REWARD
"""Value of an action that intercepts: training's target for it."""


def check_lookahead(k: object) -> int:
    """``k`` as a lookahead depth, or ValueError saying the allowed range."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k <= MAX_LOOKAHEAD:
        raise ValueError(f"lookahead must be an integer in 0..{MAX_LOOKAHEAD}, got {k!r}")
    return int(k)


def working_area_of(qmap: FunctionMap) -> tuple[float, float, float]:
    """(x_lo, x_hi, y_max) of the ball in the ball frame: the map's box, which training built
    from its working area (``tribots.learning.train.working_area``); leaving it fails."""
    lo, hi = qmap.lo, qmap.hi
    return float(lo[0]), float(hi[0]), float(hi[1])


@njit(cache=True)
def rollout_action(s: np.ndarray, ax: float, ay: float, v_max: float, steps: int) -> int:
    """Hold ``(ax, ay)`` (clipped to the drive's limit) on row ``s`` for ``steps`` physics
    steps in place, the simulator's step; return the touch outcome (``RUNNING``: none).

    The row is kept in scalars for the loop (the array is read once and written once), which
    computes the same numbers as ``sim.physics.physics_step`` at a third less time."""
    ax, ay = clip_acceleration(ax, ay)
    ux = s[BUX]
    uy = s[BUY]
    rx, ry, vx, vy, h, w, bx, by, sp = (
        s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED]
    )  # fmt: skip
    o = RUNNING
    for _ in range(steps):
        rx, ry, vx, vy, h, w, bx, by, sp = motion(
            rx, ry, vx, vy, h, w, bx, by, ux, uy, sp, ax, ay, v_max
        )
        o = touch_outcome(rx, ry, h, vx, vy, bx, by, ux, uy, sp)
        if o != RUNNING:
            break
    s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED] = (
        rx, ry, vx, vy, h, w, bx, by, sp
    )  # fmt: skip
    return o


@njit(cache=True)
def rollout_out_of_reach(s: np.ndarray, ax: float, ay: float, v_max: float, steps: int) -> bool:
    """:func:`rollout_action` without the heading, for a leaf: True if the ball stayed out of
    reach of the body all ``steps`` steps (``s`` then holds the same position, velocity and ball
    as ``rollout_action`` gives; heading and omega are left stale), False as soon as it comes
    within reach (``s`` is then half-stepped: roll out again from the parent).

    A leaf's value reads the MDP state, which has no heading, and the heading matters to the
    touch test only within reach; so most leaves skip the orientation controller's arctangent,
    which is most of a physics step's time."""
    ax, ay = clip_acceleration(ax, ay)
    ux = s[BUX]
    uy = s[BUY]
    rx, ry, vx, vy, bx, by, sp = s[RX], s[RY], s[RVX], s[RVY], s[BX], s[BY], s[BSPEED]
    for _ in range(steps):
        # motion()'s robot and ball updates, operation for operation
        vx, vy = robot_velocity_step(vx, vy, ax, ay, v_max)
        rx += vx * PHYSICS_DT
        ry += vy * PHYSICS_DT
        sp, d = ball_roll_step(sp)
        bx = bx + ux * d
        by = by + uy * d
        if not out_of_reach(bx - rx, by - ry):
            return False
    s[RX], s[RY], s[RVX], s[RVY], s[BX], s[BY], s[BSPEED] = rx, ry, vx, vy, bx, by, sp
    return True


@njit(cache=True)
def _leaf_value(
    s: np.ndarray,
    kind: int,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    mirror: int,
    x: np.ndarray,
    idx: np.ndarray,
    w: np.ndarray,
    q: np.ndarray,
) -> float:
    """max_a Q(s, a), the map read as the greedy policy reads it."""
    row_mdp_state(s, x)
    if mirror == 1:
        canonical_state(x)
    k = features(kind, x, knots, counts, strides, idx, w)
    q_values(W, idx, w, k, q)
    return q[greedy_action(q)]


@njit(cache=True)
def plan_row(
    row: np.ndarray,
    depth: int,
    kind: int,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    mirror: int,
    v_max: float,
    x_lo: float,
    x_hi: float,
    y_max: float,
    q_max: float,
    stack: np.ndarray,
    act: np.ndarray,
    best: np.ndarray,
) -> tuple[int, float]:
    """The first action of the best ``depth``-action sequence from state row ``row`` and its
    value (module docstring). ``q_max`` is at least every value the map can give (its largest
    weight); ``stack[depth + 1, STATE_SIZE]``, ``act[depth + 1]`` and ``best[depth + 1]`` are
    scratch. Depth 0 is the greedy action and max_a Q."""
    x = np.empty(STATE_DIM)
    idx = np.empty(STATE_DIM + 1, dtype=np.int64)
    w = np.empty(STATE_DIM + 1)
    q = np.empty(N_ACTIONS)
    row_mdp_state(row, x)
    mirrored = canonical_state(x) if mirror == 1 else False
    if depth == 0:
        k = features(kind, x, knots, counts, strides, idx, w)
        q_values(W, idx, w, k, q)
        a = greedy_action(q)
        return (mirror_action(a) if mirrored else a), q[a]
    # the best a deeper sequence can do: a step, then an intercept or the best leaf
    later_max = STEP_REWARD + GAMMA * max(INTERCEPT_VALUE, q_max)
    ux = row[BUX]
    uy = row[BUY]
    # element loops, not slice copies: numba's array-to-array assignment compiles its shape
    # error message (str of ints, about 4 s on a fresh cache), the same copy otherwise
    n = stack.shape[1]
    if row.shape[0] != n:
        raise ValueError("plan_row: the row's size is not the stack's")
    for j in range(n):
        stack[0, j] = row[j]
    act[0] = 0
    best[0] = -math.inf
    best_a = np.int64(0)  # not a literal 0: one compiled mirror_action (a literal made two)
    lvl = 0
    while True:
        if act[lvl] == N_ACTIONS:
            if lvl == 0:
                break
            v = STEP_REWARD + GAMMA * best[lvl]
            lvl -= 1
        else:
            a = act[lvl]
            if lvl == 0 and mirrored:
                a = mirror_action(a)
            ax, ay = action_acceleration(a, ux, uy)
            child = stack[lvl + 1]
            for j in range(n):
                child[j] = stack[lvl, j]
            leaf = lvl + 1 == depth
            if leaf and rollout_out_of_reach(child, ax, ay, v_max, HOLD_STEPS):
                o = RUNNING
            else:
                if leaf:
                    for j in range(n):
                        child[j] = stack[lvl, j]
                o = rollout_action(child, ax, ay, v_max, HOLD_STEPS)
            if o == INTERCEPT:
                v = INTERCEPT_VALUE
            elif o == CONTACT:
                v = FAIL_VALUE
            else:
                row_mdp_state(child, x)
                if leaves_working_area(x, x_lo, x_hi, y_max):
                    v = FAIL_VALUE
                elif leaf:
                    v = STEP_REWARD + GAMMA * _leaf_value(
                        child, kind, knots, counts, strides, W, mirror, x, idx, w, q
                    )
                else:
                    lvl += 1
                    act[lvl] = 0
                    best[lvl] = -math.inf
                    continue
        # v is the value of action act[lvl] at level lvl
        if v > best[lvl]:
            best[lvl] = v
            if lvl == 0:
                best_a = act[0]
        act[lvl] += 1
        if v == INTERCEPT_VALUE and INTERCEPT_VALUE >= later_max:
            act[lvl] = N_ACTIONS  # nothing later can beat intercepting now
    return (mirror_action(best_a) if mirrored else best_a), best[0]


@njit(cache=True)
def planned_actions(
    depth: int,
    kind: int,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    mirror: int,
    v_max: float,
    x_lo: float,
    x_hi: float,
    y_max: float,
    q_max: float,
    obs: np.ndarray,
    active: np.ndarray,
    out: np.ndarray,
) -> None:
    """World-frame accelerations of the planned action for every active row of ``obs``
    (inactive rows get zero): the batch scorer's counterpart of ``greedy_actions``."""
    stack = np.empty((depth + 1, STATE_SIZE))
    act = np.empty(depth + 1, dtype=np.int64)
    best = np.empty(depth + 1)
    for i in range(obs.shape[0]):
        if not active[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        a, _ = plan_row(
            obs[i], depth, kind, knots, counts, strides, W, mirror, v_max, x_lo, x_hi, y_max,
            q_max, stack, act, best,
        )  # fmt: skip
        out[i, 0], out[i, 1] = action_acceleration(a, obs[i, BUX], obs[i, BUY])


class Planner:
    """A map, its mirror flag, the robot's speed limit and a depth, with the scratch a decision
    needs: ``plan(row)`` is one decision on one state row."""

    def __init__(self, qmap: FunctionMap, mirror: bool, v_max: float, depth: int) -> None:
        self.qmap = qmap
        self.mirror = int(bool(mirror))
        self.v_max = float(v_max)
        self.depth = check_lookahead(depth)
        self.area = working_area_of(qmap)
        self.q_max = float(qmap.W.max())
        """Largest weight: no map value exceeds it (a grid cell's or a convex mix of vertices)."""
        self._stack = np.empty((self.depth + 1, STATE_SIZE))
        self._act = np.empty(self.depth + 1, dtype=np.int64)
        self._best = np.empty(self.depth + 1)

    def plan(self, row: np.ndarray) -> tuple[int, float]:
        """(action, value) of the best sequence from ``row`` (layout of ``tribots.core.state``)."""
        m = self.qmap
        a, v = plan_row(
            row, self.depth, m.kind, m.knots, m.counts, m.strides, m.W, self.mirror, self.v_max,
            *self.area, self.q_max, self._stack, self._act, self._best,
        )  # fmt: skip
        return int(a), float(v)

    def plan_batch(self, obs: np.ndarray, active: np.ndarray, out: np.ndarray) -> None:
        """``out[i]`` = the world-frame acceleration of the planned action of each active row."""
        m = self.qmap
        planned_actions(
            self.depth, m.kind, m.knots, m.counts, m.strides, m.W, self.mirror, self.v_max,
            *self.area, self.q_max, obs, active, out,
        )  # fmt: skip
