"""Hand-coded behaviours for the easy cases and as fall-backs (paper §4.3).

* :class:`Stop` -- brake to rest; always invocable, the lowest priority of every tree.
* :class:`ApproachStillBall` -- drive to a ball lying still and touch it softly with the face.
* :class:`ChaseBall` -- follow a ball rolling away and close in on it from behind.
* :class:`FaceBall` -- stop and let the orientation controller turn the robot to the ball.

``catch`` (:class:`behaviours.catch.CatchIntercept`) has a module of its own.

Every drive command carries ``face`` = the ball, so the robot's orientation controller (the
spec's, :func:`tribots.core.model.orientation_step`) keeps the front face on the ball. The soft
approaches share one velocity law (:func:`soft_approach`): the ball's velocity plus a closing
speed that falls with the remaining gap so that the face meets the ball at about
``closing_speed``, well inside the intercept's 0.6 m/s.

Angles in parameters are in degrees (they are read and written by people, in TOML files);
everything else is SI.
"""

import math

from behaviours.base import Behaviour, usable
from behaviours.params import degrees, positive, require
from tribots.core.constants import (
    A_MAX,
    BALL_DECEL,
    CONTACT_FRONT_DISTANCE,
    CYCLE_DT,
    CYCLE_STEPS,
    INTERCEPT_MAX_REL_SPEED,
    PHYSICS_DT,
)
from tribots.core.model import orientation_step, wrap_angle
from tribots.core.types import DriveCommand, WorldState

__all__ = [
    "DEFAULT_V_MAX",
    "ApproachStillBall",
    "ChaseBall",
    "FaceBall",
    "Stop",
    "ball_angle",
    "heading_error_after",
    "soft_approach",
]

DEFAULT_V_MAX = 2.5
"""Robot speed limit (m/s) the behaviours assume unless configured: the Tribots robot's, as in
the ``lattice`` and ``delay`` presets."""


def _face(world: WorldState) -> tuple[float, float] | None:
    b = world.ball
    return None if b is None else (b.x, b.y)


def _clip(ax: float, ay: float, limit: float = A_MAX) -> tuple[float, float]:
    a = math.hypot(ax, ay)
    if a > limit:
        return ax * limit / a, ay * limit / a
    return ax, ay


def ball_angle(world: WorldState) -> tuple[float, float, float]:
    """(distance robot-ball, ball speed, angle in degrees between the ball's motion and the
    line from the ball to the robot): 0 = rolling straight at the robot, 180 = straight away.
    The angle is 90 for a ball at rest. Needs a usable world."""
    b = world.ball
    r = world.robot
    rx = b.x - r.x
    ry = b.y - r.y
    d = math.hypot(rx, ry)
    s = math.hypot(b.vx, b.vy)
    if d < 1e-9 or s < 1e-12:
        return d, s, 90.0
    c = -(rx * b.vx + ry * b.vy) / (d * s)
    return d, s, math.degrees(math.acos(max(-1.0, min(1.0, c))))


def soft_approach(
    world: WorldState,
    closing_speed: float,
    braking: float,
    v_max: float,
    time_constant: float,
) -> tuple[float, float]:
    """Acceleration that brings the front face onto the ball at about ``closing_speed``.

    In the ball's frame of motion, along the line to the ball: cruise towards the ball at up
    to ``closing_speed + sqrt(2 * braking * gap)`` (``gap``: how far the ball is beyond a
    front touch), and brake as hard as needed (up to ``A_MAX``) once the speed can only just
    be brought down to ``closing_speed`` over the gap left after the cycle this command is
    held for. Across the line the relative velocity is taken out. Tracking uses
    ``time_constant`` (at least one control cycle); the ball's deceleration is fed forward;
    braking has priority over the sideways correction when the drive's limit is reached.
    """
    b = world.ball
    r = world.robot
    rx = b.x - r.x
    ry = b.y - r.y
    d = math.hypot(rx, ry)
    ex, ey = (rx / d, ry / d) if d > 1e-9 else (1.0, 0.0)
    s = math.hypot(b.vx, b.vy)
    # relative velocity of the robot with respect to the ball, along and across the line
    wx = r.vx - b.vx
    wy = r.vy - b.vy
    along = wx * ex + wy * ey
    lat_x = wx - along * ex
    lat_y = wy - along * ey
    tau = max(time_constant, CYCLE_DT)
    gap = max(0.0, d - CONTACT_FRONT_DISTANCE - max(along, 0.0) * CYCLE_DT)
    need = (along * along - closing_speed * closing_speed) / (2.0 * gap) if gap > 1e-6 else math.inf
    if along > closing_speed and need >= braking:
        a_along = -min(need, A_MAX)
    else:
        cruise = closing_speed + math.sqrt(2.0 * braking * gap)
        # cap the robot's own speed at v_max (the ball's velocity is part of the target)
        along_max = v_max - max(0.0, b.vx * ex + b.vy * ey)
        a_along = (min(cruise, max(along_max, closing_speed)) - along) / tau
        a_along = max(-A_MAX, min(A_MAX, a_along))
    a_lat_x = -lat_x / tau
    a_lat_y = -lat_y / tau
    room = math.sqrt(max(0.0, A_MAX * A_MAX - a_along * a_along))
    a_lat_x, a_lat_y = _clip(a_lat_x, a_lat_y, room)
    ax = a_along * ex + a_lat_x
    ay = a_along * ey + a_lat_y
    if s > 1e-12:
        ax -= BALL_DECEL * b.vx / s
        ay -= BALL_DECEL * b.vy / s
    return _clip(ax, ay)


def heading_error_after(world: WorldState, cycles: int = 1) -> float:
    """|heading error| (rad) to the ball after ``cycles`` control cycles of the orientation
    controller (the spec's, shared with the simulator), from the robot's heading and turn
    rate now. Needs a usable world."""
    r = world.robot
    b = world.ball
    bearing = math.atan2(b.y - r.y, b.x - r.x)
    h, w = r.heading, r.omega
    for _ in range(CYCLE_STEPS * cycles):
        h, w = orientation_step(h, w, bearing, PHYSICS_DT)
    return abs(wrap_angle(bearing - h))


def _soft_approach_parameters(
    b: Behaviour, closing_speed: float, braking: float, v_max: float, time_constant: float
) -> None:
    """Check and keep the parameters of :func:`soft_approach` on the behaviour ``b``."""
    b.closing_speed = positive("closing_speed", closing_speed)
    require(
        b.closing_speed < INTERCEPT_MAX_REL_SPEED,
        f"closing_speed must be below {INTERCEPT_MAX_REL_SPEED} m/s (the intercept's limit),"
        f" got {closing_speed}",
    )
    b.braking = positive("braking", braking)
    b.v_max = positive("v_max", v_max)
    b.time_constant = positive("time_constant", time_constant)


def _warm_orientation() -> None:
    """Call the numba kernels once, so that the first real tick does not pay for loading them
    from the cache (that takes ~100 ms, more than two control cycles)."""
    orientation_step(0.0, 0.0, 0.0, PHYSICS_DT)
    wrap_angle(0.0)


class Stop(Behaviour):
    """Brake to rest, facing the ball if there is one. Always invocable: the last option."""

    kind = "stop"

    def invocation(self, world: WorldState) -> bool:
        return True

    def commitment(self, world: WorldState) -> bool:
        return True

    def command(self, world: WorldState) -> DriveCommand:
        face = _face(world) if usable(world) is None else None
        return DriveCommand(0.0, 0.0, brake=True, face=face)


class ApproachStillBall(Behaviour):
    """Drive to a ball lying (nearly) still and touch it softly with the front face.

    Args:
        still_speed: a ball at most this fast (m/s) counts as still (invocation)
        release_speed: ... and keeps counting while at most this fast (commitment)
        closing_speed: speed (m/s) at which the face meets the ball
        braking: deceleration (m/s^2) the approach plans with (below the drive's 4 m/s^2)
        v_max: robot speed limit (m/s)
        time_constant: velocity tracking time constant (s)
    """

    kind = "approach_still_ball"

    def __init__(
        self,
        name: str | None = None,
        still_speed: float = 0.1,
        release_speed: float = 0.25,
        closing_speed: float = 0.3,
        braking: float = 2.5,
        v_max: float = DEFAULT_V_MAX,
        time_constant: float = 0.1,
    ) -> None:
        super().__init__(name)
        self.still_speed = positive("still_speed", still_speed)
        self.release_speed = positive("release_speed", release_speed)
        require(
            self.release_speed >= self.still_speed,
            f"release_speed ({release_speed}) must be >= still_speed ({still_speed})",
        )
        _soft_approach_parameters(self, closing_speed, braking, v_max, time_constant)

    def _still(self, world: WorldState, limit: float) -> bool:
        why = usable(world)
        if why is None:
            s = world.ball.speed
            if s <= limit:
                return True
            why = f"ball rolls at {s:.2f} m/s (still: <= {limit:g})"
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._still(world, self.still_speed)

    def commitment(self, world: WorldState) -> bool:
        return self._still(world, self.release_speed)

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        ax, ay = soft_approach(
            world, self.closing_speed, self.braking, self.v_max, self.time_constant
        )
        return DriveCommand(ax, ay, face=_face(world))


class ChaseBall(Behaviour):
    """Follow a ball rolling away from the robot and close in on it from behind.

    Args:
        min_speed: the ball must roll at least this fast (m/s) ...
        max_angle: ... within this angle (deg) of straight away from the robot (invocation)
        release_angle: keep chasing while within this angle (deg) (commitment)
        closing_speed: speed (m/s) at which the face meets the ball
        braking: deceleration (m/s^2) the approach plans with
        v_max: robot speed limit (m/s)
        time_constant: velocity tracking time constant (s)
    """

    kind = "chase_ball"

    def __init__(
        self,
        name: str | None = None,
        min_speed: float = 0.1,
        max_angle: float = 60.0,
        release_angle: float = 80.0,
        closing_speed: float = 0.3,
        braking: float = 2.5,
        v_max: float = DEFAULT_V_MAX,
        time_constant: float = 0.1,
    ) -> None:
        super().__init__(name)
        self.min_speed = positive("min_speed", min_speed)
        self.max_angle = degrees("max_angle", max_angle, 90.0)
        self.release_angle = degrees("release_angle", release_angle, 90.0)
        require(
            self.release_angle >= self.max_angle,
            f"release_angle ({release_angle}) must be >= max_angle ({max_angle})",
        )
        _soft_approach_parameters(self, closing_speed, braking, v_max, time_constant)

    def _away(self, world: WorldState, speed: float, angle: float) -> bool:
        why = usable(world)
        if why is None:
            _, s, a = ball_angle(world)
            if s < speed:
                why = f"ball rolls at {s:.2f} m/s (< {speed:g})"
            elif 180.0 - a > angle:
                why = f"ball rolls {180.0 - a:.0f} deg off straight away (> {angle:g})"
            else:
                return True
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._away(world, self.min_speed, self.max_angle)

    def commitment(self, world: WorldState) -> bool:
        return self._away(world, 0.5 * self.min_speed, self.release_angle)

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        ax, ay = soft_approach(
            world, self.closing_speed, self.braking, self.v_max, self.time_constant
        )
        return DriveCommand(ax, ay, face=_face(world))


class FaceBall(Behaviour):
    """Stop and let the orientation controller turn the front face to a nearby ball.

    Whether the robot faces the ball is judged with the spec's orientation controller
    (:func:`tribots.core.model.orientation_step`, shared with the simulator): the heading error
    left after one more control cycle of it.

    Args:
        near: invocable only for a ball at most this far (m); farther, the robot turns on the
            way
        tolerance: invocable when the error after a cycle exceeds this (deg) ...
        release_tolerance: ... and committed until it is at most this (deg)
    """

    kind = "face_ball"

    def __init__(
        self,
        name: str | None = None,
        near: float = 1.0,
        tolerance: float = 25.0,
        release_tolerance: float = 5.0,
    ) -> None:
        super().__init__(name)
        self.near = positive("near", near)
        self.tolerance = degrees("tolerance", tolerance)
        self.release_tolerance = degrees("release_tolerance", release_tolerance)
        _warm_orientation()
        require(
            self.release_tolerance <= self.tolerance,
            f"release_tolerance ({release_tolerance}) must be <= tolerance ({tolerance})",
        )

    def _turning(self, world: WorldState, tol: float, near: float) -> bool:
        why = usable(world)
        if why is None:
            b, r = world.ball, world.robot
            d = math.hypot(b.x - r.x, b.y - r.y)
            if d > near:
                why = f"ball is {d:.2f} m away (> {near:g})"
            else:
                err = math.degrees(heading_error_after(world))
                if err > tol:
                    return True
                why = f"faces the ball ({err:.0f} deg after a cycle, <= {tol:g})"
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._turning(world, self.tolerance, self.near)

    def commitment(self, world: WorldState) -> bool:
        return self._turning(world, self.release_tolerance, self.near + 0.5)

    def command(self, world: WorldState) -> DriveCommand:
        face = _face(world) if usable(world) is None else None
        return DriveCommand(0.0, 0.0, brake=True, face=face)
