"""The real robot's backend: body velocity to wheel set-points for a three-wheel holonomic drive.

A team connects its motor boards by implementing :class:`MotorBoard` (three methods) and its
vision by implementing :class:`Localisation` (one method); :class:`HardwareBackend` does the
rest: it integrates the commanded world-frame acceleration into a velocity set-point, turns
the robot towards the command's ``face`` point with the reference model's orientation
controller, converts body velocity to wheel speeds with :class:`ThreeWheelKinematics`, and
reads odometry back from the measured wheel speeds. ``docs/protocol.md`` ("Motor backend")
describes the same interface for a bridge written in another language.

Kinematics (robot frame: x forward, y left, angles counter-clockwise from x). Wheel ``i`` sits
at angle ``theta_i`` at distance ``L`` from the centre and rolls along the tangent
``(-sin theta_i, cos theta_i)``; with wheel radius ``r`` its angular speed is::

    w_i = (-sin(theta_i) * vx + cos(theta_i) * vy + L * omega) / r

and the body velocity follows back from the three wheel speeds by inverting that 3x3 matrix.
"""

import math
from dataclasses import dataclass, field
from typing import Protocol

from drivers.protocol import Reset
from drivers.robot.backends import Reading, ResetUnsupported, SensorsUnavailable, clip_norm
from tribots.core.constants import CYCLE_DT
from tribots.core.types import DriveCommand

Wheels = tuple[float, float, float]

BOARD_TIMEOUT_S = 0.15
"""The motor boards' own timeout: a little past the bridge's 100 ms watchdog, so the boards act
only when the bridge itself could not."""


class MotorBoard(Protocol):
    """The motor controllers of the three wheels (one PID speed loop each, on the boards)."""

    def set_wheel_speeds(self, speeds: Wheels) -> None:
        """New speed set-points, rad/s per wheel, positive turns the robot counter-clockwise."""
        ...

    def wheel_speeds(self) -> Wheels:
        """Measured wheel speeds (rad/s), same order and sign; NaN when unknown (a board that
        does not answer): the backend then sends no frame rather than a made-up odometry."""
        ...

    def stop(self) -> None:
        """Set every wheel to zero speed at once (the boards brake)."""
        ...

    # Optional: set_timeout(seconds) -- the boards stop the wheels by themselves when no
    # set-point has come for this long, the last line of defence when the bridge's own process
    # stalls (docs/protocol.md, section 7). HardwareBackend calls it once if the board has it.


class Localisation(Protocol):
    """The robot's vision: self-localisation and the ball."""

    def read(self) -> tuple[float, tuple[float, float, float] | None, tuple[float, float] | None]:
        """(time of the image (s), pose x, y, heading or None, ball x, y or None)."""
        ...


@dataclass(frozen=True)
class ThreeWheelKinematics:
    """Three omni wheels around the centre: body velocity <-> wheel speeds."""

    wheel_angles: Wheels = (math.radians(60.0), math.radians(180.0), math.radians(300.0))
    """Angle of each wheel's position from the robot's x axis (rad)."""
    base_radius: float = 0.2
    """Distance of the wheels from the centre, L (m)."""
    wheel_radius: float = 0.04
    """r (m)."""
    wheel_signs: Wheels = (1.0, 1.0, 1.0)
    """+1 or -1 per wheel: -1 where a motor is mounted (or wired) so that its positive speed
    turns the robot clockwise; the board's speeds are then negated for that wheel."""
    _inv: tuple[Wheels, Wheels, Wheels] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_inv", _inverse3(self.matrix()))

    def matrix(self) -> list[Wheels]:
        """The 3x3 matrix from body velocity (vx, vy, omega) to the board's wheel speeds
        (rad/s): row i is ``s_i * (-sin theta_i, cos theta_i, L) / r``."""
        r, big_l = self.wheel_radius, self.base_radius
        return [
            (-s * math.sin(a) / r, s * math.cos(a) / r, s * big_l / r)
            for a, s in zip(self.wheel_angles, self.wheel_signs, strict=True)
        ]

    def inverse(self) -> tuple[Wheels, Wheels, Wheels]:
        """The matrix from the board's wheel speeds (rad/s) back to body velocity."""
        return self._inv

    def wheel_speeds(self, vx: float, vy: float, omega: float) -> Wheels:
        """Wheel angular speeds (rad/s) for a body velocity (robot frame, m/s and rad/s)."""
        r, big_l = self.wheel_radius, self.base_radius
        w = [
            s * (-math.sin(a) * vx + math.cos(a) * vy + big_l * omega) / r
            for a, s in zip(self.wheel_angles, self.wheel_signs, strict=True)
        ]
        return (w[0], w[1], w[2])

    def body_velocity(self, speeds: Wheels) -> tuple[float, float, float]:
        """(vx, vy, omega) in the robot frame from wheel angular speeds (the inverse)."""
        out = [sum(row[j] * speeds[j] for j in range(3)) for row in self._inv]
        return (out[0], out[1], out[2])


def _inverse3(m: list[tuple[float, float, float]]) -> tuple[Wheels, Wheels, Wheels]:
    (a, b, c), (d, e, f), (g, h, i) = m
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    scale = max(abs(x) for row in m for x in row) ** 3
    if abs(det) < 1e-9 * scale:
        raise ValueError("wheel layout is singular: the wheels cannot drive every direction")
    inv = (
        ((e * i - f * h) / det, (c * h - b * i) / det, (b * f - c * e) / det),
        ((f * g - d * i) / det, (a * i - c * g) / det, (c * d - a * f) / det),
        ((d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det),
    )
    return inv


def _rotate(x: float, y: float, angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return c * x - s * y, s * x + c * y


class HardwareBackend:
    """A real robot: a motor board, a localisation, and the kinematics between them."""

    kind = "robot"
    capabilities: tuple[str, ...] = ()
    sim_info = None

    def __init__(
        self,
        board: MotorBoard,
        localisation: Localisation,
        kinematics: ThreeWheelKinematics | None = None,
        *,
        name: str = "robot",
        a_max: float = 4.0,
        v_max: float = 2.5,
        wheel_speed_max: float = 80.0,
        cycle_s: float = CYCLE_DT,
        board_timeout: float | None = BOARD_TIMEOUT_S,
    ) -> None:
        if board_timeout is not None and not (0.0 < board_timeout <= 1.0):
            raise ValueError(f"board_timeout must be in (0, 1] s or None, got {board_timeout!r}")
        set_timeout = getattr(board, "set_timeout", None)
        if board_timeout is not None and callable(set_timeout):
            set_timeout(board_timeout)
        self.board = board
        self.localisation = localisation
        self.kin = kinematics or ThreeWheelKinematics()
        self.name = name
        self.a_max = a_max
        self.v_max = v_max
        self.wheel_speed_max = wheel_speed_max
        self.cycle_s = cycle_s
        self.v_set = (0.0, 0.0)
        """World-frame velocity set-point (m/s)."""
        self.omega_set = 0.0
        self.heading = 0.0
        self._pose: tuple[float, float, float] | None = None
        self._ball: tuple[float, float] | None = None
        self._t = 0.0

    def _sense(self) -> None:
        t, pose, ball = self.localisation.read()
        self._t, self._ball = t, ball
        if pose is not None:
            self._pose = pose
            self.heading = pose[2]

    def step(self, cmd: DriveCommand | None) -> None:
        from tribots.core.model import orientation_step

        if cmd is None:
            self.stop()
            return
        dt = self.cycle_s
        if cmd.brake:
            self.v_set = (0.0, 0.0)
        else:
            ax, ay = clip_norm(cmd.ax, cmd.ay, self.a_max)
            vx, vy = self.v_set[0] + ax * dt, self.v_set[1] + ay * dt
            s = math.hypot(vx, vy)
            if s > self.v_max:
                vx, vy = vx * self.v_max / s, vy * self.v_max / s
            self.v_set = (vx, vy)
        if cmd.face is not None and self._pose is not None:
            bearing = math.atan2(cmd.face[1] - self._pose[1], cmd.face[0] - self._pose[0])
            _, self.omega_set = orientation_step(self.heading, self.omega_set, bearing, dt)
        else:
            self.omega_set = 0.0
        vbx, vby = _rotate(self.v_set[0], self.v_set[1], -self.heading)
        speeds = self.kin.wheel_speeds(vbx, vby, self.omega_set)
        peak = max(abs(s) for s in speeds)
        if peak > self.wheel_speed_max:  # scale all three: keeps the direction of motion
            k = self.wheel_speed_max / peak
            speeds = (speeds[0] * k, speeds[1] * k, speeds[2] * k)
        self.board.set_wheel_speeds(speeds)

    def stop(self) -> None:
        self.v_set = (0.0, 0.0)
        self.omega_set = 0.0
        self.board.stop()

    def read(self, truth: bool = False) -> Reading:
        self._sense()
        speeds = self.board.wheel_speeds()
        if not all(math.isfinite(s) for s in speeds):
            raise SensorsUnavailable("the motor board's wheel speeds are unknown")
        vbx, vby, omega = self.kin.body_velocity(speeds)
        vx, vy = _rotate(vbx, vby, self.heading)
        return Reading(t=self._t, robot_pose=self._pose, odometry=(vx, vy, omega), ball=self._ball)

    def reset(self, msg: Reset) -> None:
        raise ResetUnsupported("a real robot cannot start episodes")

    def close(self) -> None:
        self.stop()


class RecordingMotorBoard:
    """A stand-in motor board: remembers the set-points and reports them as measured."""

    def __init__(self) -> None:
        self.setpoints: Wheels = (0.0, 0.0, 0.0)
        self.history: list[Wheels] = []
        self.stops = 0
        self.timeout: float | None = None
        """The board's own timeout, once set."""

    def set_timeout(self, seconds: float) -> None:
        self.timeout = float(seconds)

    def set_wheel_speeds(self, speeds: Wheels) -> None:
        self.setpoints = (float(speeds[0]), float(speeds[1]), float(speeds[2]))
        self.history.append(self.setpoints)

    def wheel_speeds(self) -> Wheels:
        return self.setpoints

    def stop(self) -> None:
        self.stops += 1
        self.setpoints = (0.0, 0.0, 0.0)
        self.history.append(self.setpoints)


class FixedLocalisation:
    """A stand-in vision: a fixed pose and ball, time from a counter of reads."""

    def __init__(
        self,
        pose: tuple[float, float, float] | None = (0.0, 0.0, 0.0),
        ball: tuple[float, float] | None = (2.0, 0.0),
        cycle_s: float = CYCLE_DT,
    ) -> None:
        self.pose, self.ball, self.cycle_s, self.reads = pose, ball, cycle_s, 0

    def read(self) -> tuple[float, tuple[float, float, float] | None, tuple[float, float] | None]:
        self.reads += 1
        return self.reads * self.cycle_s, self.pose, self.ball
