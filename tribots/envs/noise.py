"""Sensor noise on observations: what a real robot's camera and odometry would add to the MDP
state (the standard deviations of :class:`sim.sensors.NoiseModel`, drawn from the
environment's own generator so a seeded run repeats).

The ball position relative to the robot carries the ball's and the self-localisation's noise,
the robot velocity the odometry's; the ball's speed is given as it is (a world model's
estimate of it is not modelled here).
"""

import numpy as np

from sim.sensors import NoiseModel


def add_noise(obs: np.ndarray, noise: NoiseModel, rng: np.random.Generator) -> None:
    """Add sensor noise to observation rows ``obs`` (n, 5) in place."""
    n = obs.shape[0]
    dist = np.hypot(obs[:, 0], obs[:, 1])
    sigma = np.hypot(noise.ball_sigma + noise.ball_sigma_per_m * dist, noise.pose_sigma)
    obs[:, 0:2] += rng.standard_normal((n, 2)) * sigma[:, None]
    obs[:, 2:4] += rng.standard_normal((n, 2)) * noise.odometry_sigma
