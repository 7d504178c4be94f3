"""The robot's motion between two times under the commands in the log.

The mean moves with the reference model's motion law (:func:`tribots.core.model.motion_dt`, the
simulator's step for any step length): the commanded acceleration (clipped to ``a_max``,
speed clipped to ``v_max``), integrated in steps of at most ``max_step`` as the simulator
does, and, in the forward prediction to command time, the orientation controller turning the
robot towards the ball. Which command acts when comes from the
:class:`~worldmodel.command_log.CommandLog`; before the first command takes effect the
acceleration is zero, as on the simulator.

The stepping is a numba kernel on scalars and the command log's rows: called from Python once
per frame and once per estimate, where a Python loop calling compiled steps paid the call
overhead every step.
"""

import math

import numpy as np
from numba import njit

from tribots.core.model import motion_dt, robot_velocity_step_dt, wrap_angle
from worldmodel.command_log import CommandLog, acting, segment

Ball = tuple[float, float, float, float]
"""Ball position and velocity (x, y, vx, vy) the orientation controller aims at."""


@njit(cache=True)
def _brake_step(vx: float, vy: float, dv: float) -> tuple[float, float]:
    # braking: the speed falls by dv towards rest along the direction of motion
    v = math.hypot(vx, vy)
    if v <= dv:
        return 0.0, 0.0
    return vx - vx / v * dv, vy - vy / v * dv


@njit(cache=True)
def propagate_kernel(
    x: float,
    y: float,
    h: float,
    vx: float,
    vy: float,
    w: float,
    t0: float,
    t1: float,
    rows: np.ndarray,
    lo: int,
    hi: int,
    motion: np.ndarray,
    has_ball: bool,
    bx: float,
    by: float,
    bux: float,
    buy: float,
    bs: float,
) -> tuple[float, float, float, float, float, float]:
    # :func:`propagate` on scalars: rows[lo:hi] is the command log, motion its
    # CommandLog.motion, the ball is position, unit direction of motion and speed
    v_max, a_max, decel, max_step, max_horizon = (
        motion[0],
        motion[1],
        motion[2],
        motion[3],
        motion[4],
    )
    coast = t1 - t0 - max_horizon
    if coast > 0.0:
        t1 = t0 + max_horizon
    k = acting(rows, lo, hi, t0)
    t = t0
    while t < t1:
        end, ax, ay, brake = segment(rows, lo, hi, k, t, t1)
        dur = end - t
        t = end
        k += 1
        n = max(1, math.ceil(dur / max_step - 1e-9))
        dt = dur / n
        # |v| along the segment is convex in time: if it is within the limit after the first
        # and the last step, the limit never acts and the steps need no clipping
        free = not brake and (
            math.hypot(vx + ax * dt, vy + ay * dt) <= v_max
            and math.hypot(vx + n * ax * dt, vy + n * ay * dt) <= v_max
        )
        if free and not has_ball:
            # the sum of the steps in closed form
            m = 0.5 * n * (n + 1) * dt * dt
            x += n * dt * vx + m * ax
            y += n * dt * vy + m * ay
            vx += n * dt * ax
            vy += n * dt * ay
            h += w * dur
            continue
        # a brake step sets the velocity itself; the motion law then moves on a zero command,
        # without the speed limit (braking only slows)
        if brake:
            ax = ay = 0.0
        vm = math.inf if brake else v_max
        dv = a_max * dt
        for _ in range(n):
            if brake:
                vx, vy = _brake_step(vx, vy, dv)
            if has_ball:
                x, y, vx, vy, h, w, bx, by, bs = motion_dt(
                    x, y, vx, vy, h, w, bx, by, bux, buy, bs, ax, ay, vm, decel, dt
                )
            else:
                vx, vy = robot_velocity_step_dt(vx, vy, ax, ay, vm, dt)
                x += vx * dt
                y += vy * dt
                h += w * dt
    if coast > 0.0:
        x += vx * coast
        y += vy * coast
        h += w * coast
    return x, y, wrap_angle(h), vx, vy, w


def ball_args(ball: Ball | None) -> tuple[bool, float, float, float, float, float]:
    # (has_ball, x, y, unit direction x, y, speed) of the ball the orientation controller aims at
    if ball is None:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    bx, by, bvx, bvy = ball
    bs = math.hypot(bvx, bvy)
    if bs > 0.0:
        return True, bx, by, bvx / bs, bvy / bs, bs
    return True, bx, by, 0.0, 0.0, 0.0


def propagate(
    s: list[float], t0: float, t1: float, log: CommandLog, ball: Ball | None
) -> list[float]:
    """Robot state ``[x, y, heading, vx, vy, omega]`` moved from ``t0`` to ``t1``.

    The reference model's motion law (:func:`tribots.core.model.motion_dt`): per step velocity,
    position, then the heading aimed at the ball's position before it moves, the ball rolling
    on. Steps are at most ``max_step`` long, evenly cut between command changes. Braking takes
    the speed down by ``a_max`` towards rest, never past it. Without a ball the heading keeps
    its rate. Past ``max_horizon`` from ``t0`` the robot coasts (see the config).
    """
    x, y, h, vx, vy, w = s
    return list(
        propagate_kernel(
            x, y, h, vx, vy, w, t0, t1, log.rows, log.lo, log.hi, log.motion, *ball_args(ball)
        )
    )
