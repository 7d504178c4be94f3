"""Numba physics of the reference model: one physics step and one control cycle.

The order inside a step is the spec's: robot velocity and position, robot heading (aimed at
the ball before it moves), ball, contact check. ``physics_step`` works on one state row so
that the batch runner here and the Q-learning kernels share it.
"""

import math

import numpy as np
from numba import njit

from tribots.core.constants import (
    A_MAX,
    BALL_RADIUS,
    CYCLE_STEPS,
    FACE_HALF_WIDTH,
    FACE_X,
    INTERCEPT_MAX_REL_SPEED,
    ROBOT_RADIUS,
)
from tribots.core.model import motion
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
    TIMEOUT,
)

_TOUCH_RADIUS_SQ = (ROBOT_RADIUS + BALL_RADIUS) ** 2 * (1.0 + 1e-9)


@njit(cache=True)
def body_distance(cx: float, cy: float) -> tuple[float, bool]:
    """Distance from a point in the robot frame to the body, and whether it faces the front.

    The body is the disc of radius 0.25 m cut at x = 0.15 m. Points inside the disc part give
    a negative distance; the spec only asks whether the distance is at most the ball radius.
    """
    if cx >= FACE_X and abs(cy) <= FACE_HALF_WIDTH:
        return cx - FACE_X, True
    r = math.sqrt(cx * cx + cy * cy)
    if ROBOT_RADIUS * cx <= FACE_X * r:
        return r - ROBOT_RADIUS, False
    dy = abs(cy) - FACE_HALF_WIDTH
    return math.sqrt((cx - FACE_X) ** 2 + dy * dy), False


@njit(cache=True)
def clip_acceleration(ax: float, ay: float) -> tuple[float, float]:
    """Scale a commanded acceleration to at most ``A_MAX``; non-finite commands become zero."""
    if not (math.isfinite(ax) and math.isfinite(ay)):
        return 0.0, 0.0
    n = math.sqrt(ax * ax + ay * ay)
    if n > A_MAX:
        if math.isinf(n):
            # the squares overflowed (|a| > ~1e154): scale down first to keep the direction
            m = max(abs(ax), abs(ay))
            ax /= m
            ay /= m
            n = math.sqrt(ax * ax + ay * ay)
        return ax * A_MAX / n, ay * A_MAX / n
    return ax, ay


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
    # (4) contact, in the robot frame; no body point is farther than ROBOT_RADIUS from the
    # centre, so a ball centre beyond ROBOT_RADIUS + BALL_RADIUS cannot touch (skip the trig)
    dx = s[BX] - s[RX]
    dy = s[BY] - s[RY]
    if dx * dx + dy * dy > _TOUCH_RADIUS_SQ:
        return RUNNING
    c = math.cos(s[HEADING])
    sn = math.sin(s[HEADING])
    cx = c * dx + sn * dy
    cy = -sn * dx + c * dy
    dist, front = body_distance(cx, cy)
    if dist > BALL_RADIUS:
        return RUNNING
    if front:
        rvx = s[BUX] * sp_new - vx
        rvy = s[BUY] * sp_new - vy
        if rvx * rvx + rvy * rvy <= INTERCEPT_MAX_REL_SPEED**2:
            return INTERCEPT
    return CONTACT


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
