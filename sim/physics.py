"""Numba physics of the reference model: one physics step and one control cycle.

The order inside a step is the spec's: robot velocity and position, robot heading (aimed at
the ball before it moves), ball, contact check. ``physics_step`` works on one state row so
that the batch runner here and the Q-learning kernels share it. The motion law, the drive's
clip and the touch test are core's (:mod:`tribots.core.model`, :mod:`tribots.core.contact`),
shared with the behaviours that plan on the model; they are re-exported here.
"""

import numpy as np
from numba import njit

from tribots.core.constants import CYCLE_STEPS
from tribots.core.contact import touch_outcome
from tribots.core.model import clip_acceleration, motion
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    OMEGA,
    RUNNING,
    RVX,
    RVY,
    RX,
    RY,
    TIMEOUT,
)

__all__ = ["advance_cycle", "physics_step"]


@njit(cache=True)
def physics_step(s: np.ndarray, ax: float, ay: float, v_max: float) -> int:
    """Advance one state row by one physics step in place; return the outcome code.

    ``(ax, ay)`` is the commanded acceleration in the world frame, already within ``A_MAX``.
    Returns ``INTERCEPT`` or ``CONTACT`` on the first touch, else ``RUNNING``.
    """
    # (1) robot, (2) heading, (3) ball
    rx, ry, vx, vy, h, w, bx, by, sp_new = motion(
        s[RX],
        s[RY],
        s[RVX],
        s[RVY],
        s[HEADING],
        s[OMEGA],
        s[BX],
        s[BY],
        s[BUX],
        s[BUY],
        s[BSPEED],
        ax,
        ay,
        v_max,
    )
    s[RX] = rx
    s[RY] = ry
    s[RVX] = vx
    s[RVY] = vy
    s[HEADING] = h
    s[OMEGA] = w
    s[BX] = bx
    s[BY] = by
    s[BSPEED] = sp_new
    # (4) contact
    return touch_outcome(rx, ry, h, vx, vy, bx, by, s[BUX], s[BUY], sp_new)


@njit(cache=True)
def advance_cycle(
    states: np.ndarray,
    acc: np.ndarray,
    v_max: float,
    outcome: np.ndarray,
    end_step: np.ndarray,
    first_step: int,
    max_steps: int,
) -> int:
    """Run one control cycle (``CYCLE_STEPS`` physics steps) for every running episode.

    ``acc[i]`` is held for the cycle. A touch or the step limit ends an episode: ``outcome[i]``
    gets its code and ``end_step[i]`` the index of the last physics step (the outcome's time is
    ``(end_step + 1) * dt``). Returns how many episodes are still running.
    """
    running = 0
    for i in range(states.shape[0]):
        if outcome[i] != RUNNING:
            continue
        ax, ay = clip_acceleration(acc[i, 0], acc[i, 1])
        s = states[i]
        for k in range(CYCLE_STEPS):
            step = first_step + k
            o = physics_step(s, ax, ay, v_max)
            if o != RUNNING:
                outcome[i] = o
                end_step[i] = step
                break
            if step + 1 >= max_steps:
                outcome[i] = TIMEOUT
                end_step[i] = step
                break
        if outcome[i] == RUNNING:
            running += 1
    return running
