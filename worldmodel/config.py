"""The world model's settings: sensor noise it assumes, the delays it compensates, track rules.

The defaults match the simulator's noisy sensors (``sim.sensors.NoiseModel``) and the
reference model (``tribots.core.model``); a real robot overrides the noise figures it measured.
"""

import math
from dataclasses import dataclass, replace
from typing import Protocol

from tribots.core.constants import A_MAX, BALL_DECEL, CYCLE_DT, PHYSICS_DT


class DelaysLike(Protocol):
    """What :meth:`WorldModelConfig.for_preset` reads of a simulator preset (duck-typed, so
    the world model need not import ``sim``)."""

    command_delay_cycles: int
    observation_delay_cycles: int
    v_max: float


@dataclass(frozen=True)
class WorldModelConfig:
    """Everything the filters assume; all SI units, times in seconds."""

    # latency
    observation_age: float = 0.0
    """How old a frame is when it reaches the controller: ``estimate()`` without a time takes
    "now" to be the last frame's time plus this."""
    command_dead_time: float = 0.0
    """Time from issuing a command to its taking effect; estimates are predicted this far
    past "now", to the moment the command being decided acts."""
    cycle: float = CYCLE_DT
    """Nominal time between frames, to size the coasting limit of the ball track."""

    # robot drive (the known input of the robot filter)
    v_max: float | None = None
    """Speed limit the drive enforces, or None if the model should not clip."""
    a_max: float = A_MAX
    """Commands above this acceleration are scaled down to it, as the drive does."""
    max_step: float = PHYSICS_DT
    """Longest integration step of the robot's motion between two times."""

    # robot sensors and process noise
    pose_sigma: float = 0.02
    heading_sigma: float = math.radians(1.0)
    odometry_sigma: float = 0.05
    odometry_omega_sigma: float = 0.05
    """The simulator's odometry reports omega exactly; a real robot's does not."""
    robot_accel_sigma: float = 0.5
    """How far (m/s^2) the real acceleration strays from the commanded one."""
    robot_alpha_sigma: float = 6.0
    """Angular acceleration noise (rad/s^2): the orientation controller is only approximately
    known (it aims at the true ball, the model at the estimate)."""

    # ball
    ball_decel: float = BALL_DECEL
    ball_sigma: float = 0.01
    """Ball position noise at zero distance (m) ..."""
    ball_sigma_per_m: float = 0.02
    """... plus this much per metre of distance from the robot."""
    ball_accel_sigma: float = 0.05
    """White acceleration noise of the ball (m/s^2) on top of the known deceleration. The
    simulated ball follows the model exactly; a real one (bumps, uneven carpet) wants more."""
    ball_init_speed_sigma: float = 2.0
    """Prior spread of each velocity component of a new track (m/s)."""
    ball_gate: float = 13.8
    """Mahalanobis distance squared above which a detection is an outlier (chi-square with
    2 degrees of freedom: 99.9 %)."""
    ball_confirm_after: int = 2
    """Consistent detections before a new track is reported (one outlier never starts one)."""
    ball_lost_after: int = 10
    """Frames in a row without an accepted detection after which the track is dropped."""
    ball_max_coast: float = 0.5
    """Longest time (s) a track survives without an accepted detection, whatever the frame
    count (frames may be lost)."""
    ball_fallback_distance: float = 3.0
    """Distance (m) assumed for the noise of a detection before the robot's pose is known."""

    stale_after: float = 0.2
    """An estimate for a "now" more than this past the last frame is stale."""
    max_horizon: float = 1.0
    """Longest stretch (s) the robot's motion is integrated step by step; beyond it the model
    coasts at constant velocity. Nothing that far from a frame is fresh, and step-by-step
    integration over a long silence would cost without bound."""
    max_commands: int = 1000
    """Commands kept while no frame arrives to retire them (40 s at 25 Hz)."""

    def __post_init__(self) -> None:
        for name in ("observation_age", "command_dead_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not self.max_step > 0.0:
            raise ValueError(f"max_step must be > 0, got {self.max_step}")
        if self.ball_confirm_after < 1 or self.ball_lost_after < 1:
            raise ValueError("ball_confirm_after and ball_lost_after must be >= 1")
        if self.stale_after <= self.observation_age:
            raise ValueError("stale_after must exceed observation_age")
        if self.max_horizon <= self.stale_after + self.command_dead_time:
            raise ValueError("max_horizon must exceed stale_after + command_dead_time")
        if self.max_commands < 1:
            raise ValueError("max_commands must be >= 1")

    @classmethod
    def for_preset(cls, preset: DelaysLike, **overrides: object) -> "WorldModelConfig":
        """The settings for a simulator preset: its delays and speed limit are known."""
        base = cls(
            observation_age=preset.observation_delay_cycles * CYCLE_DT,
            command_dead_time=preset.command_delay_cycles * CYCLE_DT,
            v_max=preset.v_max,
        )
        return replace(base, **overrides)
