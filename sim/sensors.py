"""Sensor realism: what a robot's camera and odometry would report of a simulator state.

With ``noisy=False`` a frame carries the true state exactly (the spec's presets); with
``noisy=True`` it carries the noise of a real middle-size robot, seeded, so a noisy run is
reproducible. The numbers are the defaults of :class:`NoiseModel`.
"""

import math
from dataclasses import dataclass

import numpy as np

from sim.batch import Episode
from tribots.core.constants import CYCLE_DT
from tribots.core.state import BX, BY, HEADING, OMEGA, RVX, RVY, RX, RY
from tribots.core.types import SensorFrame


@dataclass(frozen=True)
class NoiseModel:
    """Noise of the sensors (standard deviations, probabilities per frame)."""

    ball_sigma: float = 0.01
    """Ball position noise at zero distance (m) ..."""
    ball_sigma_per_m: float = 0.02
    """... plus this much per metre of distance from the robot."""
    pose_sigma: float = 0.02
    """Self-localisation position noise (m)."""
    heading_sigma: float = math.radians(1.0)
    odometry_sigma: float = 0.05
    """Odometry velocity noise per axis (m/s)."""
    ball_miss: float = 0.05
    """Probability that a frame has no ball detection."""
    outlier: float = 0.01
    """Probability that a ball detection is a false one anywhere on the field."""
    field_half_length: float = 9.0
    """Half the field, for outliers (m); the field is centred on the origin."""
    field_half_width: float = 6.0


class SensorModel:
    """Turns simulator state rows into :class:`SensorFrame` objects."""

    def __init__(self, noisy: bool = False, seed: int = 0, noise: NoiseModel | None = None):
        self.noisy = noisy
        self.noise = noise or NoiseModel()
        self._rng = np.random.default_rng(seed)
        self._seq = 0
        self.last_outlier = False
        """Whether the last frame's ball detection was a false one (for scoring filters)."""

    def frame(self, row: np.ndarray, t: float) -> SensorFrame:
        """The frame of state ``row`` taken at time ``t``; numbered in order of calls."""
        seq = self._seq
        self._seq += 1
        self.last_outlier = False
        v = row.tolist() if isinstance(row, np.ndarray) else row  # one call, not 8 scalars
        rx, ry, h = float(v[RX]), float(v[RY]), float(v[HEADING])
        vx, vy, w = float(v[RVX]), float(v[RVY]), float(v[OMEGA])
        bx, by = float(v[BX]), float(v[BY])
        if not self.noisy:
            return SensorFrame(seq, t, (rx, ry, h), (vx, vy, w), (bx, by))
        n, rng = self.noise, self._rng
        pose = (
            rx + rng.normal(0.0, n.pose_sigma),
            ry + rng.normal(0.0, n.pose_sigma),
            h + rng.normal(0.0, n.heading_sigma),
        )
        odo = (vx + rng.normal(0.0, n.odometry_sigma), vy + rng.normal(0.0, n.odometry_sigma), w)
        ball: tuple[float, float] | None
        if rng.random() < n.ball_miss:
            ball = None
        elif rng.random() < n.outlier:
            self.last_outlier = True
            ball = (
                rng.uniform(-n.field_half_length, n.field_half_length),
                rng.uniform(-n.field_half_width, n.field_half_width),
            )
        else:
            sigma = n.ball_sigma + n.ball_sigma_per_m * math.hypot(bx - rx, by - ry)
            ball = (bx + rng.normal(0.0, sigma), by + rng.normal(0.0, sigma))
        return SensorFrame(seq, t, pose, odo, ball)


def observation_time(episode: Episode) -> float:
    """Time of the state ``episode.observe()`` returns now (older on presets with a delay)."""
    return max(0, episode.cycle - episode.preset.observation_delay_cycles) * CYCLE_DT


def sense(episode: Episode, sensors: SensorModel) -> SensorFrame | None:
    """The frame a controller receives at the episode's current cycle, stamped with the time
    its state was taken; None when the delay leaves nothing new (the second cycle on a preset
    with a one-cycle observation delay sees the initial state again)."""
    d = episode.preset.observation_delay_cycles
    if 0 < episode.cycle <= d:
        return None
    return sensors.frame(episode.observe(), observation_time(episode))
