"""Hand-coded behaviours for the easy cases and as fall-backs (paper §4.3).

* :class:`Stop` -- brake to rest; always invocable, the lowest priority of every tree.
* :class:`ApproachStillBall` -- drive to a ball lying still and touch it softly with the face.
* :class:`ChaseBall` -- follow a ball rolling away and close in on it from behind.
* :class:`CatchIntercept` -- the ``catch`` controller of :mod:`tribots.core.steering` (the
  baseline the learned policy is measured against) as a behaviour, with its delay prediction.
* :class:`FaceBall` -- stop and let the orientation controller turn the robot to the ball.

Every drive command carries ``face`` = the ball, so the robot's orientation controller (the
spec's, :func:`tribots.core.model.orientation_step`) keeps the front face on the ball. The soft
approaches share one velocity law (:func:`soft_approach`): the ball's velocity plus a closing
speed that falls with the remaining gap so that the face meets the ball at about
``closing_speed``, well inside the intercept's 0.6 m/s.

Angles in parameters are in degrees (they are read and written by people, in TOML files);
everything else is SI.
"""

import math

import numpy as np

from behaviours.base import Behaviour, drive_acceleration, usable
from tribots.core.constants import (
    A_MAX,
    BALL_DECEL,
    CONTACT_FRONT_DISTANCE,
    CYCLE_DT,
    CYCLE_STEPS,
    INTERCEPT_MAX_REL_SPEED,
    PHYSICS_DT,
)
from tribots.core.latency import CommandsInFlight
from tribots.core.model import orientation_step, wrap_angle
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    OMEGA,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)
from tribots.core.steering import catch_directions, catch_planned
from tribots.core.types import DriveCommand, WorldState

__all__ = [
    "DEFAULT_V_MAX",
    "ApproachStillBall",
    "CatchIntercept",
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


def _check(cond: bool, what: str) -> None:
    if not cond:
        raise ValueError(what)


def _positive(name: str, v: float) -> float:
    v = float(v)
    _check(math.isfinite(v) and v > 0.0, f"{name} must be a positive number, got {v!r}")
    return v


def _angle(name: str, v: float, hi: float = 180.0) -> float:
    v = float(v)
    _check(0.0 <= v <= hi, f"{name} must be between 0 and {hi:g} degrees, got {v!r}")
    return v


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
        self.still_speed = _positive("still_speed", still_speed)
        self.release_speed = _positive("release_speed", release_speed)
        _check(
            self.release_speed >= self.still_speed,
            f"release_speed ({release_speed}) must be >= still_speed ({still_speed})",
        )
        self.closing_speed = _positive("closing_speed", closing_speed)
        _check(
            self.closing_speed < INTERCEPT_MAX_REL_SPEED,
            f"closing_speed must be below {INTERCEPT_MAX_REL_SPEED} m/s (the intercept's limit),"
            f" got {closing_speed}",
        )
        self.braking = _positive("braking", braking)
        self.v_max = _positive("v_max", v_max)
        self.time_constant = _positive("time_constant", time_constant)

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
        self.min_speed = _positive("min_speed", min_speed)
        self.max_angle = _angle("max_angle", max_angle, 90.0)
        self.release_angle = _angle("release_angle", release_angle, 90.0)
        _check(
            self.release_angle >= self.max_angle,
            f"release_angle ({release_angle}) must be >= max_angle ({max_angle})",
        )
        self.closing_speed = _positive("closing_speed", closing_speed)
        _check(
            self.closing_speed < INTERCEPT_MAX_REL_SPEED,
            f"closing_speed must be below {INTERCEPT_MAX_REL_SPEED} m/s, got {closing_speed}",
        )
        self.braking = _positive("braking", braking)
        self.v_max = _positive("v_max", v_max)
        self.time_constant = _positive("time_constant", time_constant)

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


class CatchIntercept(Behaviour):
    """The ``catch`` controller (:func:`tribots.core.steering.catch_kernel`) as a behaviour.

    The kernel plans a rendezvous of the front face with the ball, replanned every cycle. With
    delays configured it predicts the state, through the commands in flight, to the time the
    command it issues takes effect, as the batch policy ``catch`` does; the commands in flight
    are the ones the controller reports through :meth:`sent` (whichever behaviour chose them),
    so the tree's root must be told each command sent. With a world model that compensates the
    latency itself, leave the delays at 0.

    Args:
        max_angle: invocable when the ball rolls within this angle (deg) of straight at the
            robot; 180 (default): any ball, moving or still
        release_margin: the commitment allows this many degrees more ...
        slow_speed: ... and holds for any ball slower than this (m/s): a ball that comes to
            rest is still catch's to take (the planner handles a ball at rest)
        v_max: robot speed limit (m/s)
        horizon: latest meeting time the planner considers (s)
        command_delay_cycles: control cycles between issuing a command and its effect
        observation_delay_cycles: age of the world state in control cycles
    """

    kind = "catch"

    def __init__(
        self,
        name: str | None = None,
        max_angle: float = 180.0,
        release_margin: float = 20.0,
        slow_speed: float = 0.2,
        v_max: float = DEFAULT_V_MAX,
        horizon: float = 3.0,
        command_delay_cycles: int = 0,
        observation_delay_cycles: int = 0,
    ) -> None:
        super().__init__(name)
        self.max_angle = _angle("max_angle", max_angle)
        self.release_margin = _angle("release_margin", release_margin)
        self.slow_speed = float(slow_speed)
        _check(self.slow_speed >= 0.0, f"slow_speed must be >= 0, got {slow_speed!r}")
        self.v_max = _positive("v_max", v_max)
        self.horizon = _positive("horizon", horizon)
        for n, v in (
            ("command_delay_cycles", command_delay_cycles),
            ("observation_delay_cycles", observation_delay_cycles),
        ):
            _check(
                isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 50,
                f"{n} must be an integer between 0 and 50, got {v!r}",
            )
        self.command_delay_cycles = command_delay_cycles
        self.observation_delay_cycles = observation_delay_cycles
        self._obs = np.zeros((1, STATE_SIZE))
        self._rows = np.zeros((1, STATE_SIZE))
        self._predicted = np.zeros((1, STATE_SIZE))
        self._active = np.ones(1, dtype=np.bool_)
        self._out = np.zeros((1, 2))
        self._in_flight = CommandsInFlight(1, command_delay_cycles, observation_delay_cycles)
        """The accelerations sent (zero: nothing acted before the first)."""
        # load the kernels now (a row that is not active), not on the first tick
        self._active[0] = False
        catch_directions(self._obs, self._active, self._rows)
        self._in_flight.predict(self._rows, self._active, self.v_max, self._predicted)
        catch_planned(self._rows, self._active, self.v_max, self.horizon, self._out)
        self._active[0] = True

    def _ok(self, world: WorldState, angle: float, slow: float) -> bool:
        why = usable(world)
        if why is None:
            if angle >= 180.0:
                return True
            _, s, a = ball_angle(world)
            if s < slow:
                return True
            if s <= 1e-3:
                why = "ball is not rolling"
            elif a > angle:
                why = f"ball rolls {a:.0f} deg off straight at the robot (> {angle:g})"
            else:
                return True
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._ok(world, self.max_angle, 0.0)

    def commitment(self, world: WorldState) -> bool:
        return self._ok(world, self.max_angle + self.release_margin, self.slow_speed)

    def sent(self, command: DriveCommand, world: WorldState) -> None:
        r = world.robot
        self._in_flight.issued(np.asarray(drive_acceleration(command, r.vx, r.vy)))

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        r = world.robot
        b = world.ball
        row = self._obs[0]
        row[RX] = r.x
        row[RY] = r.y
        row[RVX] = r.vx
        row[RVY] = r.vy
        row[HEADING] = r.heading
        row[OMEGA] = r.omega
        row[BX] = b.x
        row[BY] = b.y
        s = math.hypot(b.vx, b.vy)
        row[BUX] = b.vx / s if s > 0.0 else 0.0
        row[BUY] = b.vy / s if s > 0.0 else 0.0
        row[BSPEED] = s
        catch_directions(self._obs, self._active, self._rows)
        rows = self._rows
        if self._in_flight.depth:
            self._in_flight.predict(rows, self._active, self.v_max, self._predicted)
            rows = self._predicted
        catch_planned(rows, self._active, self.v_max, self.horizon, self._out)
        return DriveCommand(float(self._out[0, 0]), float(self._out[0, 1]), face=(b.x, b.y))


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
        self.near = _positive("near", near)
        self.tolerance = _angle("tolerance", tolerance)
        self.release_tolerance = _angle("release_tolerance", release_tolerance)
        _warm_orientation()
        _check(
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
