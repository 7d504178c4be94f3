"""Constants and shared kernels of the reference model (``SPEC-intercept.md``).

Every package that reasons about the robot (the simulator, the baselines, the behaviours,
learning) takes its numbers from here, so that a change to the model is one edit. The
orientation controller lives here too: the spec makes it part of the environment, and the
behaviours must run the very same controller on the real robot.
"""

import math

from numba import njit

# Time.
PHYSICS_DT = 0.01
"""Physics step in seconds."""
CYCLE_STEPS = 4
"""Physics steps per 40 ms control cycle."""
CYCLE_DT = PHYSICS_DT * CYCLE_STEPS
ACTION_CYCLES = 6
"""Control cycles a learned-policy action is held (0.24 s), as in the paper."""

# Ball.
BALL_RADIUS = 0.11
BALL_DECEL = 0.5
"""Rolling deceleration of the ball in m/s^2 (the spec's choice)."""

# Robot body: disc of radius 0.25 m cut by a flat front face at x = 0.15 m.
ROBOT_RADIUS = 0.25
FACE_X = 0.15
FACE_HALF_WIDTH = 0.2
CONTACT_FRONT_DISTANCE = FACE_X + BALL_RADIUS
"""Distance from robot centre to ball centre at a straight-on front touch (0.26 m)."""

# Robot drive.
A_MAX = 4.0
"""Largest commanded acceleration in m/s^2."""

# Orientation controller.
HEADING_GAIN = 8.0
OMEGA_MAX = 3.0
OMEGA_DOT_MAX = 12.0

# Intercept.
INTERCEPT_MAX_REL_SPEED = 0.6
"""Largest ball-minus-robot speed of a front touch that counts as an intercept."""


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
