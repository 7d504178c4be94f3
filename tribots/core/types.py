"""The messages of one control cycle: what the robot senses, what the controller believes,
what it commands.

``SensorFrame`` comes from the robot (or the simulator standing in for it), ``WorldState`` is
the world model's estimate that behaviours read, ``DriveCommand`` is what a behaviour asks of
the drive. All are in SI units and in the world (field) frame unless a name says otherwise.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """One cycle's sensor readings, stamped with the time they were taken.

    ``t`` is on the robot's clock (s). A missing reading is ``None``: the camera did not see
    the ball, or self-localisation failed this cycle.
    """

    seq: int
    """Increasing frame number; a gap means frames were lost."""
    t: float
    """Time the sensors were read (s)."""
    robot_pose: tuple[float, float, float] | None
    """Vision self-localisation: x, y (m), heading (rad)."""
    odometry: tuple[float, float, float]
    """Wheel odometry: vx, vy (m/s, world frame), omega (rad/s)."""
    ball: tuple[float, float] | None
    """Ball centre seen by the camera, x, y (m), or None when not seen."""
    motors_stopped: bool = False
    """The robot side's watchdog has stopped the motors (no valid command in time)."""


@dataclass(frozen=True, slots=True)
class RobotState:
    """Pose and velocity of the robot."""

    x: float
    y: float
    heading: float
    vx: float
    vy: float
    omega: float


@dataclass(frozen=True, slots=True)
class BallState:
    """Position and velocity of the ball's centre."""

    x: float
    y: float
    vx: float
    vy: float

    @property
    def speed(self) -> float:
        return float(np.hypot(self.vx, self.vy))


@dataclass(frozen=True)
class WorldState:
    """What the controller believes at time ``t``: the input of every behaviour.

    ``t`` is the time the estimate refers to; with latency compensation it is the time the
    next command takes effect, not the time of the last measurement.
    """

    t: float
    robot: RobotState
    ball: BallState | None
    """None while no ball track exists."""
    robot_cov: np.ndarray | None = None
    """Covariance of (x, y, heading, vx, vy), or None where unknown (the true state)."""
    ball_cov: np.ndarray | None = None
    """Covariance of the ball's (x, y, vx, vy), or None where unknown."""
    stale: bool = False
    """No fresh sensor data: the link is silent or the robot stopped; behaviours must stop."""
    info: dict = field(default_factory=dict)
    """Free-form diagnostics (track age, gated outliers, ...), never needed to decide."""


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """A drive command: a world-frame acceleration, or a request to brake to rest.

    The heading is not commanded directly: the orientation controller of the reference model
    (``tribots.core.model.orientation_step``) turns the robot towards ``face``, as in the paper,
    where the robot always faces the ball. The simulator's physics aims at the true ball, as
    the spec defines the environment; a real robot's bridge aims at ``face``.
    """

    ax: float
    ay: float
    brake: bool = False
    """Bring the robot to rest as fast as the drive allows; ``ax``/``ay`` are ignored."""
    face: tuple[float, float] | None = None
    """World point to turn towards (the estimated ball), or None to hold the heading."""

    @staticmethod
    def stop() -> "DriveCommand":
        return DriveCommand(0.0, 0.0, brake=True)
