"""Seeded test cases: the initial states the spec draws uniformly over a preset's area.

The draws are made in a fixed order from one ``numpy.random.Generator`` so that a seed names
the same test set on every machine and in every version that keeps this file's order.
"""

import math

import numpy as np

from sim.presets import DEFAULT_TEST_SEED, Preset
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, RVX, RVY, STATE_SIZE


def make_cases(preset: Preset, n: int, seed: int = DEFAULT_TEST_SEED) -> np.ndarray:
    """Draw ``n`` initial states for ``preset`` as an ``(n, STATE_SIZE)`` array.

    Robot at the origin facing the ball, at rest in heading; ball at a distance uniform by
    area and a bearing uniform in the wedge, rolling roughly at the robot; robot velocity
    uniform over the disc of radius ``v_max``.
    """
    if n < 0:
        raise ValueError(f"number of cases must be >= 0, got {n}")
    return draw_cases(preset, n, np.random.default_rng(seed))


def draw_cases(preset: Preset, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` initial states drawn from ``rng`` (the distribution of :func:`make_cases`, which
    is this with a fresh generator of its seed); environments reset from their own ``rng``."""
    r = np.sqrt(rng.uniform(preset.r_min**2, preset.r_max**2, n))
    phi = rng.uniform(-preset.half_angle, preset.half_angle, n)
    speed = rng.uniform(preset.ball_speed_min, preset.vb_max, n)
    ball_dir = phi + math.pi + rng.uniform(-preset.ball_dir_spread, preset.ball_dir_spread, n)
    v_robot = preset.v_max * np.sqrt(rng.uniform(0.0, 1.0, n))
    v_angle = rng.uniform(-math.pi, math.pi, n)

    s = np.zeros((n, STATE_SIZE))
    s[:, RVX] = v_robot * np.cos(v_angle)
    s[:, RVY] = v_robot * np.sin(v_angle)
    s[:, HEADING] = phi
    s[:, BX] = r * np.cos(phi)
    s[:, BY] = r * np.sin(phi)
    s[:, BUX] = np.cos(ball_dir)
    s[:, BUY] = np.sin(ball_dir)
    s[:, BSPEED] = speed
    return s
