"""The reference model's touch test: does the ball touch the robot, and is it an intercept.

The last part of a physics step (``SPEC-intercept.md``), after :func:`tribots.core.model.motion`.
It lives in core so that the simulator (``sim.physics``) and a behaviour planning on the model
(:mod:`tribots.core.planner`) judge a touch by one implementation.
"""

import math

from numba import njit

from tribots.core.constants import (
    BALL_RADIUS,
    FACE_HALF_WIDTH,
    FACE_X,
    INTERCEPT_MAX_REL_SPEED,
    ROBOT_RADIUS,
)
from tribots.core.state import CONTACT, INTERCEPT, RUNNING

__all__ = ["body_distance", "out_of_reach", "touch_outcome"]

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
def out_of_reach(dx: float, dy: float) -> bool:
    """The ball centre at ``(dx, dy)`` from the robot centre cannot touch the body.

    No body point is farther than ``ROBOT_RADIUS`` from the centre, so beyond
    ``ROBOT_RADIUS + BALL_RADIUS`` no heading can make it touch: the cheap test that lets the
    touch test (and a planner) skip the trigonometry."""
    return dx * dx + dy * dy > _TOUCH_RADIUS_SQ


@njit(cache=True)
def touch_outcome(
    rx: float,
    ry: float,
    heading: float,
    vx: float,
    vy: float,
    bx: float,
    by: float,
    ux: float,
    uy: float,
    speed: float,
) -> int:
    """``INTERCEPT``, ``CONTACT`` or ``RUNNING`` for robot and ball after a step's motion.

    Checked in the robot frame. No body point is farther than ``ROBOT_RADIUS`` from the
    centre, so a ball centre beyond ``ROBOT_RADIUS + BALL_RADIUS`` cannot touch (the trig is
    skipped). A front-face touch with the ball-minus-robot speed at most 0.6 m/s intercepts.
    """
    dx = bx - rx
    dy = by - ry
    if out_of_reach(dx, dy):
        return RUNNING
    c = math.cos(heading)
    sn = math.sin(heading)
    cx = c * dx + sn * dy
    cy = -sn * dx + c * dy
    dist, front = body_distance(cx, cy)
    if dist > BALL_RADIUS:
        return RUNNING
    if front:
        rvx = ux * speed - vx
        rvy = uy * speed - vy
        if rvx * rvx + rvy * rvy <= INTERCEPT_MAX_REL_SPEED**2:
            return INTERCEPT
    return CONTACT
