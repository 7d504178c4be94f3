"""The shared kernels of the reference model (``SPEC-intercept.md``).

Every package that reasons about the robot (the simulator, the baselines, the behaviours,
learning) steps it with these kernels and takes its numbers from
:mod:`tribots.core.constants`, so that a change to the model is one edit. The
orientation controller lives here too: the spec makes it part of the environment, and the
behaviours must run the very same controller on the real robot.
"""

import math

import numpy as np
from numba import njit

from tribots.core.constants import (
    A_MAX,
    BALL_DECEL,
    HEADING_GAIN,
    OMEGA_DOT_MAX,
    OMEGA_MAX,
    PHYSICS_DT,
)
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, OMEGA, RVX, RVY, RX, RY


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """Map an angle to [-pi, pi).

    Angles within one turn of the range (all the physics produces) take the branch, which
    gives the same result as the general formula without its division and floor.
    """
    if -math.pi <= a < math.pi:
        return a
    if math.pi <= a < 3.0 * math.pi:
        return a - 2.0 * math.pi
    if -3.0 * math.pi <= a < -math.pi:
        return a + 2.0 * math.pi
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    # rounding in the division can leave w an ulp outside the range: fold it back
    if w < -math.pi:
        return w + 2.0 * math.pi
    if w >= math.pi:
        return w - 2.0 * math.pi
    return w


@njit(cache=True)
def orientation_step(
    heading: float, omega: float, bearing: float, dt: float
) -> tuple[float, float]:
    """One step of the orientation controller that turns the robot to face ``bearing``.

    Returns the new (heading, omega). Proportional on the wrapped error, with the rate and the
    angular acceleration limited as the real robot's are.
    """
    err = wrap_angle(bearing - heading)
    w_cmd = min(max(HEADING_GAIN * err, -OMEGA_MAX), OMEGA_MAX)
    dw = min(max(w_cmd - omega, -OMEGA_DOT_MAX * dt), OMEGA_DOT_MAX * dt)
    omega = omega + dw
    heading = wrap_angle(heading + omega * dt)
    return heading, omega


@njit(cache=True)
def robot_velocity_step_dt(
    vx: float, vy: float, ax: float, ay: float, v_max: float, dt: float
) -> tuple[float, float]:
    """The robot's velocity after a step of ``dt``: ``v += a*dt``, then scaled to ``v_max``."""
    vx = vx + ax * dt
    vy = vy + ay * dt
    v2 = vx * vx + vy * vy
    # the root only where the limit may bind (a margin far wider than the rounding): the same
    # numbers as taking it every step, at a sixth less time per physics step
    if v2 > 0.9999 * v_max * v_max:
        v = math.sqrt(v2)
        if v > v_max:
            vx *= v_max / v
            vy *= v_max / v
    return vx, vy


@njit(cache=True)
def robot_velocity_step(
    vx: float, vy: float, ax: float, ay: float, v_max: float
) -> tuple[float, float]:
    """The robot's velocity after one physics step: ``v += a*dt``, then scaled to ``v_max``."""
    return robot_velocity_step_dt(vx, vy, ax, ay, v_max, PHYSICS_DT)


@njit(cache=True)
def ball_roll_step_dt(speed: float, decel: float, dt: float) -> tuple[float, float]:
    """The ball's speed after a step of ``dt`` at deceleration ``decel``, and the distance it
    rolled in it.

    Constant deceleration until it stops; the distance is the trapezoid of the two speeds.
    """
    new = max(0.0, speed - decel * dt)
    return new, 0.5 * (speed + new) * dt


@njit(cache=True)
def ball_roll_step(speed: float) -> tuple[float, float]:
    """The ball's speed after one physics step and the distance it rolled in it."""
    return ball_roll_step_dt(speed, BALL_DECEL, PHYSICS_DT)


@njit(cache=True)
def motion_dt(
    rx: float,
    ry: float,
    vx: float,
    vy: float,
    heading: float,
    omega: float,
    bx: float,
    by: float,
    ux: float,
    uy: float,
    speed: float,
    ax: float,
    ay: float,
    v_max: float,
    decel: float,
    dt: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """:func:`motion` over a step of ``dt`` with the ball decelerating at ``decel``: what a
    model integrating between arbitrary times (the world model) runs."""
    vx, vy = robot_velocity_step_dt(vx, vy, ax, ay, v_max, dt)
    rx += vx * dt
    ry += vy * dt
    heading, omega = orientation_step(heading, omega, math.atan2(by - ry, bx - rx), dt)
    speed, d = ball_roll_step_dt(speed, decel, dt)
    return rx, ry, vx, vy, heading, omega, bx + ux * d, by + uy * d, speed


@njit(cache=True)
def motion(
    rx: float,
    ry: float,
    vx: float,
    vy: float,
    heading: float,
    omega: float,
    bx: float,
    by: float,
    ux: float,
    uy: float,
    speed: float,
    ax: float,
    ay: float,
    v_max: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """One physics step of robot and ball, everything but the contact check.

    The spec's order: robot velocity and position, heading (aimed at the ball before it
    moves), ball. Returns (rx, ry, vx, vy, heading, omega, bx, by, speed). Scalars in and out,
    so that the simulator's hot loop passes no arrays (numba reference-counts those per call).
    """
    return motion_dt(
        rx, ry, vx, vy, heading, omega, bx, by, ux, uy, speed, ax, ay, v_max, BALL_DECEL, PHYSICS_DT
    )


@njit(cache=True)
def motion_step(s: np.ndarray, ax: float, ay: float, v_max: float) -> None:
    """:func:`motion` on a state row (layout of :mod:`tribots.core.state`), in place: what a
    controller predicting its own latency with the model runs."""
    (s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED]) = motion(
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


@njit(cache=True)
def clip_acceleration(ax: float, ay: float) -> tuple[float, float]:
    """Scale a commanded acceleration to at most ``A_MAX``; non-finite commands become zero.

    The drive's limit, applied to every command before :func:`motion` (the simulator, and a
    planner rolling the model out, clip alike)."""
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
