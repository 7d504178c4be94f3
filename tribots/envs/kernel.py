"""The one numba kernel of the environments: every environment of a batch advanced by one
action of the MDP (24 physics steps, 0.24 s), as training's ``run_action`` and the batch
scorer's ``BatchSim`` step it, with the rewards, outcomes and observations of the MDP.

The single environment is a batch of one, so the single and the vector environment are the
same computation; the tests hold both to the batch scorer (``tribots eval``).
"""

import math

import numpy as np
from numba import njit

from tribots.core.constants import A_MAX, CYCLE_STEPS
from tribots.core.contact import touch_outcome
from tribots.core.mdp import (
    FAIL_VALUE,
    INTERCEPT_REWARD,
    STEP_REWARD,
    action_acceleration,
    leaves_working_area,
    row_mdp_state,
)
from tribots.core.model import clip_acceleration, motion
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
    TIMEOUT,
)

_ACTIONS = 8
_ACTION_COS = np.array([math.cos(k * (math.pi / 4.0)) for k in range(_ACTIONS)])
_ACTION_SIN = np.array([math.sin(k * (math.pi / 4.0)) for k in range(_ACTIONS)])
"""cos and sin of each action's angle, as :func:`action_acceleration` computes them (a look-up
instead of two calls into libm per environment and step)."""

EXIT = 4
"""Outcome code of an episode ended by the ball leaving the working area (a failing end of
the MDP, like a touch that is not an intercept); the simulator's codes are 0..3."""


@njit(cache=True)
def step_intercepts(
    states: np.ndarray,
    history: np.ndarray,
    steps_done: np.ndarray,
    prev_acc: np.ndarray,
    actions: np.ndarray,
    resetting: np.ndarray,
    v_max: float,
    hold_cycles: int,
    cmd_delay_cycles: int,
    obs_delay_cycles: int,
    max_steps: int,
    exits_fail: int,
    x_lo: float,
    x_hi: float,
    y_max: float,
    obs: np.ndarray,
    reward: np.ndarray,
    outcome: np.ndarray,
) -> None:
    """Advance every environment not ``resetting`` by one action; fill ``obs``, ``reward`` and
    ``outcome`` (``RUNNING``, ``INTERCEPT``, ``CONTACT``, ``TIMEOUT`` or ``EXIT``).

    ``actions[i]`` (0..7) is held ``hold_cycles`` control cycles; the previous action
    (``prev_acc``, zero after a reset) acts for the first ``cmd_delay_cycles`` of them. The
    observation is the MDP state of the state at the start of the control cycle
    ``obs_delay_cycles - 1`` before the last one stepped (the state now without a delay), as
    ``BatchSim.observe`` gives it; ``history[i, c % obs_delay_cycles]`` keeps the state at
    the start of cycle c. ``steps_done[i]`` counts physics steps since the reset; at
    ``max_steps`` an episode times out (a touch on that step wins). A resetting environment (its
    new state already drawn) has its counters cleared and only gets its observation.
    """
    n = states.shape[0]
    x = np.empty(obs.shape[1])
    d = obs_delay_cycles
    cmd_steps = cmd_delay_cycles * CYCLE_STEPS
    hold = hold_cycles * CYCLE_STEPS
    for i in range(n):
        s = states[i]
        if resetting[i]:
            steps_done[i] = 0
            prev_acc[i, 0] = 0.0
            prev_acc[i, 1] = 0.0
            row_mdp_state(s, x)
            obs[i, :] = x
            reward[i] = 0.0
            outcome[i] = RUNNING
            continue
        ux = s[BUX]
        uy = s[BUY]
        k = actions[i]
        if 0 <= k < _ACTIONS:
            # the table holds the same cos and sin of k * pi / 4 that action_acceleration takes
            c = _ACTION_COS[k]
            sn = _ACTION_SIN[k]
            ax, ay = A_MAX * (c * ux - sn * uy), A_MAX * (c * uy + sn * ux)
        else:
            ax, ay = action_acceleration(k, ux, uy)
        ax, ay = clip_acceleration(ax, ay)
        px = prev_acc[i, 0]
        py = prev_acc[i, 1]
        # the row in scalars for the loop, as tribots.core.planner.rollout_action keeps it: the
        # same numbers as sim.physics.physics_step at a third less time
        rx, ry, vx, vy, h, w, bx, by, sp = (
            s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED]
        )  # fmt: skip
        o = RUNNING
        t = steps_done[i]
        # the steps this action may take before the timeout (at least one, as the step that
        # reaches max_steps is still played and a touch on it wins)
        lim = hold
        if max_steps - t < lim:
            lim = max(1, max_steps - t)
        if d == 0:
            # no observation delay (the training presets): no history to keep, and the two
            # phases (the previous action for cmd_steps, then this one) as two plain loops
            n1 = min(cmd_steps, lim)
            for _ in range(n1):
                rx, ry, vx, vy, h, w, bx, by, sp = motion(
                    rx, ry, vx, vy, h, w, bx, by, ux, uy, sp, px, py, v_max
                )
                o = touch_outcome(rx, ry, h, vx, vy, bx, by, ux, uy, sp)
                t += 1
                if o != RUNNING:
                    break
            if o == RUNNING:
                for _ in range(n1, lim):
                    rx, ry, vx, vy, h, w, bx, by, sp = motion(
                        rx, ry, vx, vy, h, w, bx, by, ux, uy, sp, ax, ay, v_max
                    )
                    o = touch_outcome(rx, ry, h, vx, vy, bx, by, ux, uy, sp)
                    t += 1
                    if o != RUNNING:
                        break
        else:
            for j in range(lim):
                if t % CYCLE_STEPS == 0:
                    r = history[i, (t // CYCLE_STEPS) % d]
                    r[RX], r[RY], r[RVX], r[RVY], r[HEADING], r[OMEGA] = rx, ry, vx, vy, h, w
                    r[BX], r[BY], r[BUX], r[BUY], r[BSPEED] = bx, by, ux, uy, sp
                if j < cmd_steps:
                    cx, cy = px, py
                else:
                    cx, cy = ax, ay
                rx, ry, vx, vy, h, w, bx, by, sp = motion(
                    rx, ry, vx, vy, h, w, bx, by, ux, uy, sp, cx, cy, v_max
                )
                o = touch_outcome(rx, ry, h, vx, vy, bx, by, ux, uy, sp)
                t += 1
                if o != RUNNING:
                    break
        if o == RUNNING and t >= max_steps:
            o = TIMEOUT
        s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED] = (
            rx, ry, vx, vy, h, w, bx, by, sp
        )  # fmt: skip
        steps_done[i] = t
        prev_acc[i, 0] = ax
        prev_acc[i, 1] = ay
        if d > 0:
            c = max(0, (t - 1) // CYCLE_STEPS - d + 1)
            row_mdp_state(history[i, c % d], x)
        else:
            row_mdp_state(s, x)
        obs[i, :] = x
        if o == RUNNING and exits_fail == 1 and leaves_working_area(x, x_lo, x_hi, y_max):
            o = EXIT
        if o == INTERCEPT:
            reward[i] = STEP_REWARD + INTERCEPT_REWARD
        elif o == RUNNING or o == TIMEOUT:
            reward[i] = STEP_REWARD
        else:
            reward[i] = FAIL_VALUE
        outcome[i] = o
