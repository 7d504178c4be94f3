"""The intercept task as an MDP (``SPEC-intercept.md``): the 5-D state, the actions, rewards.

The state is taken in the ball frame: origin at the robot centre, x along the ball's direction
of motion, y 90 degrees counter-clockwise from it. Training and the learned-intercept
behaviour both call :func:`mdp_state`, so that what the policy learned and what it is shown
on the robot are the same thing.
"""

import math

import numpy as np
from numba import njit

from tribots.core.constants import A_MAX
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, RVX, RVY, RX, RY

STATE_DIM = 5
"""(ball x, ball y, robot vx, robot vy, ball speed) in the ball frame."""
N_ACTIONS = 8
"""Accelerations of magnitude A_MAX in directions k * 45 degrees of the ball frame."""
GAMMA = 0.92
"""Discount per action step."""
STEP_REWARD = -0.2
INTERCEPT_REWARD = 500.0
FAIL_VALUE = STEP_REWARD / (1.0 - GAMMA)
"""Value of a failing end: endless punishment (-2.5), never worth more than going on."""


@njit(cache=True)
def mdp_state(
    rel_x: float,
    rel_y: float,
    rvx: float,
    rvy: float,
    ux: float,
    uy: float,
    speed: float,
    out: np.ndarray,
) -> None:
    """Write the 5-D MDP state into ``out``.

    ``(rel_x, rel_y)`` is the ball centre minus the robot centre and ``(rvx, rvy)`` the robot
    velocity, both in the world frame; ``(ux, uy)`` is the unit direction the ball rolls in
    and ``speed`` its speed.
    """
    out[0] = rel_x * ux + rel_y * uy
    out[1] = -rel_x * uy + rel_y * ux
    out[2] = rvx * ux + rvy * uy
    out[3] = -rvx * uy + rvy * ux
    out[4] = speed


@njit(cache=True)
def leaves_working_area(x: np.ndarray, x_lo: float, x_hi: float, y_max: float) -> bool:
    """Whether MDP state ``x`` is outside the working area (ball x outside [x_lo, x_hi], or
    |y| beyond y_max on either side): there a trajectory fails. One test, so that training
    (:mod:`tribots.learning.qlearn`) and the lookahead (:mod:`tribots.core.planner`) agree."""
    return x[0] < x_lo or x[0] > x_hi or abs(x[1]) > y_max


@njit(cache=True)
def mirror_action(k: int) -> int:
    """The action that mirrors action ``k`` in the ball frame's y axis."""
    return (N_ACTIONS - k) % N_ACTIONS


@njit(cache=True)
def canonical_state(x: np.ndarray) -> bool:
    """Mirror ``x`` in place into the half y >= 0; return True if it was mirrored.

    The task is symmetric in y, so a map over y >= 0 serves both halves: an action chosen in
    the mirrored state is mirrored back with :func:`mirror_action`.
    """
    if x[1] < 0.0:
        x[1] = -x[1]
        x[3] = -x[3]
        return True
    return False


@njit(cache=True)
def action_acceleration(k: int, ux: float, uy: float) -> tuple[float, float]:
    """World-frame acceleration of action ``k`` for a ball rolling along ``(ux, uy)``."""
    th = k * (math.pi / 4.0)
    c = math.cos(th)
    s = math.sin(th)
    return A_MAX * (c * ux - s * uy), A_MAX * (c * uy + s * ux)


@njit(cache=True)
def row_mdp_state(row: np.ndarray, out: np.ndarray) -> None:
    """The MDP state of a simulator state row."""
    mdp_state(
        row[BX] - row[RX],
        row[BY] - row[RY],
        row[RVX],
        row[RVY],
        row[BUX],
        row[BUY],
        row[BSPEED],
        out,
    )


@njit(cache=True)
def greedy_action(q: np.ndarray) -> int:
    """The action of largest value (the first of equals, so ties break the same way)."""
    best = 0
    for a in range(1, q.shape[0]):
        if q[a] > q[best]:
            best = a
    return best


def mdp_states(rows: np.ndarray) -> np.ndarray:
    """The MDP states of simulator state rows ``(n, 11)`` -> ``(n, 5)``: :func:`mdp_state`'s
    arithmetic in numpy, the same numbers, for batches seen from Python (a kernel call per
    row would cost more than the arithmetic)."""
    from tribots.core.state import BSPEED, BUX, BUY, BX, BY, RVX, RVY, RX, RY

    dx, dy = rows[:, BX] - rows[:, RX], rows[:, BY] - rows[:, RY]
    ux, uy = rows[:, BUX], rows[:, BUY]
    vx, vy = rows[:, RVX], rows[:, RVY]
    out = np.empty((rows.shape[0], STATE_DIM))
    out[:, 0] = dx * ux + dy * uy
    out[:, 1] = -dx * uy + dy * ux
    out[:, 2] = vx * ux + vy * uy
    out[:, 3] = -vx * uy + vy * ux
    out[:, 4] = rows[:, BSPEED]
    return out


_COS = np.array([math.cos(k * (math.pi / 4.0)) for k in range(N_ACTIONS)])
_SIN = np.array([math.sin(k * (math.pi / 4.0)) for k in range(N_ACTIONS)])


def action_accelerations(actions: np.ndarray, ux: np.ndarray, uy: np.ndarray) -> np.ndarray:
    """World-frame accelerations ``(n, 2)`` of actions ``(n,)`` for balls rolling along
    ``(ux, uy)``: :func:`action_acceleration`'s arithmetic in numpy."""
    c = _COS[actions]
    s = _SIN[actions]
    out = np.empty((len(actions), 2))
    out[:, 0] = A_MAX * (c * ux - s * uy)
    out[:, 1] = A_MAX * (c * uy + s * ux)
    return out
