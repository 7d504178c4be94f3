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
from tribots.core.records import maker
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, OMEGA, RVX, RVY, RX, RY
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


_Readings = tuple[
    tuple[float, float, float], tuple[float, float, float], tuple[float, float] | None
]
"""Pose, odometry, ball (None: not seen) of one frame."""


class SensorModel:
    """Turns simulator state rows into :class:`SensorFrame` objects."""

    def __init__(self, noisy: bool = False, seed: int = 0, noise: NoiseModel | None = None):
        self.noisy = noisy
        self.noise = noise or NoiseModel()
        self._rng = np.random.default_rng(seed)
        self._seq = 0
        self.last_outlier = False
        """Whether the last frame's ball detection was a false one (for scoring filters)."""
        self._noise_checked: NoiseModel | None = None
        self._noise_plain = False
        """Whether ``_noise_checked`` (the last noise model seen) is fit for the draws in one
        call (:func:`_plain_sigmas`)."""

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
            return _sensor_frame(seq, t, (rx, ry, h), (vx, vy, w), (bx, by), False)
        return _sensor_frame(seq, t, *self._noisy(rx, ry, h, vx, vy, w, bx, by), False)

    def readings(self, v: list[float]) -> _Readings:
        """What :meth:`frame` reports of a state row given as a list of its floats
        (``row.tolist()`` of a float64 row), without the frame: pose, odometry, ball. Counts
        as a frame (the numbering and the draws go on as if it were one) and sets
        :attr:`last_outlier`. For the simulator server, which sends the three."""
        self._seq += 1
        self.last_outlier = False
        rx, ry, vx, vy, h, w, bx, by, _, _, _ = v  # the row's order (checked at import)
        if not self.noisy:
            return (rx, ry, h), (vx, vy, w), (bx, by)
        return self._noisy(rx, ry, h, vx, vy, w, bx, by)

    def _noisy(
        self, rx: float, ry: float, h: float, vx: float, vy: float, w: float, bx: float, by: float
    ) -> _Readings:
        """The noisy readings of these true values (floats)."""
        n, rng = self.noise, self._rng
        if n is not self._noise_checked:
            self._noise_checked, self._noise_plain = n, _plain_sigmas(n)
        if not self._noise_plain:
            return self._noisy_checked(rx, ry, h, vx, vy, w, bx, by)
        # The five draws of rng.normal(0.0, sigma) in one call of the same generator: normal
        # is loc + scale * standard_normal, in that order, so each number is the same bit for
        # bit (and with loc 0.0 a fused multiply-add gives the same too).
        zx, zy, zh, zvx, zvy = rng.standard_normal(5).tolist()
        ps, os = n.pose_sigma, n.odometry_sigma
        pose = (rx + (0.0 + ps * zx), ry + (0.0 + ps * zy), h + (0.0 + n.heading_sigma * zh))
        odo = (vx + (0.0 + os * zvx), vy + (0.0 + os * zvy), w)
        if rng.random() < n.ball_miss:
            return pose, odo, None
        if rng.random() < n.outlier:
            self.last_outlier = True
            ball = (
                rng.uniform(-n.field_half_length, n.field_half_length),
                rng.uniform(-n.field_half_width, n.field_half_width),
            )
            return pose, odo, ball
        sigma = n.ball_sigma + n.ball_sigma_per_m * math.hypot(bx - rx, by - ry)
        zbx, zby = rng.standard_normal(2).tolist()
        return pose, odo, (bx + (0.0 + sigma * zbx), by + (0.0 + sigma * zby))

    def _noisy_checked(
        self, rx: float, ry: float, h: float, vx: float, vy: float, w: float, bx: float, by: float
    ) -> _Readings:
        """The noisy readings drawn one ``rng.normal`` at a time, which checks each sigma (a
        noise model of sigmas other than positive finite floats)."""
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
        return pose, odo, ball


def _plain_sigmas(n: NoiseModel) -> bool:
    """Whether every sigma of ``n`` is a positive finite float, so that ``rng.normal``'s check
    of its scale (which refuses a negative one, even -0.0) cannot fail and the draws can be
    made in one call (:meth:`SensorModel._noisy`)."""
    return (
        all(
            type(x) is float and 0.0 < x < math.inf
            for x in (n.pose_sigma, n.heading_sigma, n.odometry_sigma, n.ball_sigma)
        )
        and type(n.ball_sigma_per_m) is float
        and 0.0 <= n.ball_sigma_per_m < math.inf
    )


if (RX, RY, RVX, RVY, HEADING, OMEGA, BX, BY, BUX, BUY, BSPEED) != tuple(range(11)):
    raise ImportError("sim.sensors: SensorModel.readings unpacks the state row in its order")


_sensor_frame = maker(SensorFrame)
"""A :class:`SensorFrame` by position through its slots (the same frozen instance)."""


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
    return sensors.frame(episode.observed_list(), observation_time(episode))
