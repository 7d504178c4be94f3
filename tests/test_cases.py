"""Seeded test cases: the spec's distribution for each preset, and determinism.

The preset numbers are the spec's table, written out here so that a wrong preset fails.
Distribution checks are Kolmogorov-Smirnov distances against the spec's CDFs, with the
alpha = 0.001 critical value 1.95 / sqrt(n): a wrong distribution (e.g. r uniform instead
of uniform by area) is far outside it.
"""

import math

import numpy as np
import pytest

from sim.cases import DEFAULT_TEST_SEED, make_cases
from sim.presets import PRESETS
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

SPEC = {
    # r_max, half angle, vb_max, vr_max (= v_max)
    "grid": (1.5, math.radians(30.0), 0.5, 1.0),
    "lattice": (5.0, math.radians(45.0), 3.5, 2.5),
    "delay": (5.0, math.radians(45.0), 3.5, 2.5),
}
R_MIN = 0.5
SPEED_MIN = 0.1
SPREAD = math.radians(30.0)
N = 20_000
KS_CRIT = 1.95 / math.sqrt(N)
EPS = 1e-12


def ks_distance(x: np.ndarray, cdf) -> float:
    x = np.sort(x)
    n = len(x)
    f = cdf(x)
    i = np.arange(1, n + 1)
    return float(max(np.max(i / n - f), np.max(f - (i - 1) / n)))


def uniform_cdf(lo, hi):
    return lambda x: np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def angle_diff(a, b):
    return (a - b + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(scope="module", params=sorted(SPEC))
def drawn(request):
    name = request.param
    return name, make_cases(PRESETS[name], N, seed=DEFAULT_TEST_SEED)


def test_preset_table_matches_spec():
    for name, (r_max, half, vb_max, v_max) in SPEC.items():
        p = PRESETS[name]
        assert (p.r_max, p.vb_max, p.v_max, p.r_min, p.ball_speed_min) == (
            r_max,
            vb_max,
            v_max,
            R_MIN,
            SPEED_MIN,
        )
        assert p.half_angle == pytest.approx(half, abs=EPS)
        assert p.ball_dir_spread == pytest.approx(SPREAD, abs=EPS)
    assert (PRESETS["delay"].command_delay_cycles, PRESETS["delay"].observation_delay_cycles) == (
        3,
        1,
    )
    for name in ("grid", "lattice"):
        assert PRESETS[name].command_delay_cycles == 0
        assert PRESETS[name].observation_delay_cycles == 0


def test_shape_and_robot_start(drawn):
    name, s = drawn
    assert s.shape == (N, STATE_SIZE)
    assert s.dtype == np.float64
    assert np.all(np.isfinite(s))
    assert np.all(s[:, RX] == 0.0) and np.all(s[:, RY] == 0.0)
    assert np.all(s[:, OMEGA] == 0.0)
    # the robot faces the ball
    bearing = np.arctan2(s[:, BY], s[:, BX])
    assert np.allclose(angle_diff(s[:, HEADING], bearing), 0.0, atol=1e-12, rtol=0)


def test_ball_distance_uniform_by_area(drawn):
    name, s = drawn
    r_max = SPEC[name][0]
    r = np.hypot(s[:, BX], s[:, BY])
    assert r.min() >= R_MIN - EPS and r.max() <= r_max + EPS
    # half the area lies inside r = sqrt((0.5^2 + r_max^2) / 2)
    r_half = math.sqrt((R_MIN**2 + r_max**2) / 2)
    frac = np.mean(r <= r_half)
    assert abs(frac - 0.5) < 4 * math.sqrt(0.25 / N)
    # and a plain uniform r would put only (r_half - 0.5)/(r_max - 0.5) < 0.5 there, so this
    # separates them; the full CDF: F(r) = (r^2 - 0.25) / (r_max^2 - 0.25)
    assert ks_distance(r, lambda x: (x * x - R_MIN**2) / (r_max**2 - R_MIN**2)) < KS_CRIT
    assert ks_distance(r, uniform_cdf(R_MIN, r_max)) > 5 * KS_CRIT


def test_ball_bearing_in_the_wedge(drawn):
    name, s = drawn
    half = SPEC[name][1]
    phi = np.arctan2(s[:, BY], s[:, BX])
    assert np.all(np.abs(phi) <= half + EPS)
    assert ks_distance(phi, uniform_cdf(-half, half)) < KS_CRIT


def test_ball_speed(drawn):
    name, s = drawn
    vb_max = SPEC[name][2]
    sp = s[:, BSPEED]
    assert sp.min() >= SPEED_MIN and sp.max() <= vb_max
    assert ks_distance(sp, uniform_cdf(SPEED_MIN, vb_max)) < KS_CRIT


def test_ball_direction_within_30_degrees_of_the_robot(drawn):
    _, s = drawn
    assert np.allclose(np.hypot(s[:, BUX], s[:, BUY]), 1.0, atol=1e-12, rtol=0)
    to_robot = np.arctan2(-s[:, BY], -s[:, BX])
    dev = angle_diff(np.arctan2(s[:, BUY], s[:, BUX]), to_robot)
    assert np.all(np.abs(dev) <= SPREAD + 1e-9)
    assert ks_distance(dev, uniform_cdf(-SPREAD, SPREAD)) < KS_CRIT
    # the ball rolls towards the robot's side: its velocity has a positive component to it
    assert np.all(-(s[:, BUX] * s[:, BX] + s[:, BUY] * s[:, BY]) > 0)


def test_robot_velocity_uniform_over_the_disc(drawn):
    name, s = drawn
    v_max = SPEC[name][3]
    v = np.hypot(s[:, RVX], s[:, RVY])
    assert v.max() <= v_max + EPS
    # uniform over the disc: (|v| / v_max)^2 ~ U(0, 1), angle ~ U(-pi, pi)
    assert ks_distance((v / v_max) ** 2, uniform_cdf(0.0, 1.0)) < KS_CRIT
    assert ks_distance(np.arctan2(s[:, RVY], s[:, RVX]), uniform_cdf(-math.pi, math.pi)) < KS_CRIT
    # and not uniform in |v| (which would crowd the centre)
    assert ks_distance(v / v_max, uniform_cdf(0.0, 1.0)) > 5 * KS_CRIT


def test_components_are_independent(drawn):
    # draws come from separate streams: no strong correlation between distance, bearing,
    # speed and robot velocity
    _, s = drawn
    r = np.hypot(s[:, BX], s[:, BY])
    cols = np.stack([r, np.arctan2(s[:, BY], s[:, BX]), s[:, BSPEED], s[:, RVX], s[:, RVY]])
    c = np.corrcoef(cols)
    off = c[~np.eye(len(cols), dtype=bool)]
    assert np.all(np.abs(off) < 5 / math.sqrt(N))


@pytest.mark.parametrize("name", sorted(SPEC))
def test_same_seed_same_cases(name):
    p = PRESETS[name]
    a = make_cases(p, 500, seed=42)
    b = make_cases(p, 500, seed=42)
    assert np.array_equal(a, b)
    assert np.array_equal(make_cases(p, 50), make_cases(p, 50, seed=DEFAULT_TEST_SEED))
    c = make_cases(p, 500, seed=43)
    # different seeds: no row in common
    assert not np.any(np.all(a == c, axis=1))


def test_other_seeds_also_match_the_distribution():
    p = PRESETS["lattice"]
    r_max = SPEC["lattice"][0]
    for seed in (0, 1, 99):
        s = make_cases(p, N, seed=seed)
        r = np.hypot(s[:, BX], s[:, BY])
        assert ks_distance(r, lambda x: (x * x - R_MIN**2) / (r_max**2 - R_MIN**2)) < KS_CRIT


def test_case_count():
    p = PRESETS["grid"]
    assert make_cases(p, 0).shape == (0, STATE_SIZE)
    assert make_cases(p, 1).shape == (1, STATE_SIZE)
    with pytest.raises(ValueError):
        make_cases(p, -1)
