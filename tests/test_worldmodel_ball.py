"""Ball filter on synthetic tracks: the rolling model, convergence, gating, loss and recovery,
a stopped ball, consistency (NEES), and the filterpy 2.0.0 shape pitfall.

Tracks are made with the spec's rolling rule (constant deceleration 0.5 m/s^2 until the ball
stops) and Gaussian position noise; expected values come from the spec, not from the filter.
"""

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from worldmodel import BallFilter, WorldModelConfig, roll

DT = 0.04
DECEL = 0.5  # spec
SIGMA = 0.05


def track(p0, v0, n, dt=DT):
    """True (x, y, vx, vy) at k * dt, k = 0..n-1, by the spec's rule in 0.01 s steps."""
    out = []
    px, py = p0
    s = math.hypot(*v0)
    ux, uy = (v0[0] / s, v0[1] / s) if s > 0 else (0.0, 0.0)
    steps = round(dt / 0.01)
    for _ in range(n):
        out.append((px, py, ux * s, uy * s))
        for _ in range(steps):
            s2 = max(0.0, s - DECEL * 0.01)
            d = 0.5 * (s + s2) * 0.01
            px, py, s = px + ux * d, py + uy * d, s2
    return np.array(out)


def run(
    bf: BallFilter, zs, sigma=SIGMA, dt=DT, t0=0.0
) -> tuple[list[str], list[np.ndarray], list[np.ndarray]]:
    outcomes, xs, Ps = [], [], []
    for k, z in enumerate(zs):
        bf.predict(t0 + k * dt)
        outcomes.append(bf.update(None if z is None else (z[0], z[1]), sigma))
        xs.append(bf.x.copy())
        Ps.append(bf.P.copy())
    return outcomes, xs, Ps


def noisy(truth, rng, sigma=SIGMA):
    return truth[:, :2] + rng.normal(0.0, sigma, (len(truth), 2))


# ------------------------------------------------------------------ the rolling model


def test_roll_is_the_spec_rule_in_closed_form():
    for v0, t in [((2.0, -1.0), 1.0), ((0.3, 0.0), 1.0), ((0.0, 0.0), 2.0), ((-3.0, 1.5), 2.96)]:
        truth = track((1.0, 2.0), v0, round(t / 0.04) + 1)[-1]
        got = roll(1.0, 2.0, v0[0], v0[1], t, DECEL)
        np.testing.assert_allclose(got, truth, atol=1e-12)


def test_roll_stops_exactly():
    # 0.3 m/s stops after 0.6 s having rolled 0.3^2 / (2 * 0.5) = 0.09 m
    x, y, vx, vy = roll(0.0, 0.0, 0.3, 0.0, 5.0, DECEL)
    assert (vx, vy) == (0.0, 0.0)
    assert x == pytest.approx(0.09) and y == 0.0


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(0, 4),
    st.floats(0, 4),
)
def test_roll_never_reverses_and_composes(vx, vy, t1, t2):
    a = roll(0.0, 0.0, vx, vy, t1, DECEL)
    b = roll(*a, t2, DECEL)
    s0, s1, s2 = math.hypot(vx, vy), math.hypot(a[2], a[3]), math.hypot(b[2], b[3])
    assert s2 <= s1 + 1e-12 <= s0 + 2e-12
    # velocity keeps its direction or is zero: never points backwards
    assert a[2] * vx + a[3] * vy >= 0.0 and b[2] * vx + b[3] * vy >= 0.0
    np.testing.assert_allclose(b, roll(0.0, 0.0, vx, vy, t1 + t2, DECEL), atol=1e-9)


# ------------------------------------------------------------------ filterpy shape pitfall


def test_filterpy_pitfall_is_real():
    """filterpy 2.0.0: a 1-D z with H given reshapes the state to (4, 2); the guard matters."""
    kf = KalmanFilter(dim_x=4, dim_z=2)
    H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    kf.update(np.array([1.0, 2.0]), H=H)
    assert kf.x.shape == (4, 2)


@pytest.mark.parametrize("kind", [tuple, list, np.array])
def test_state_keeps_its_column_shape(kind):
    bf = BallFilter(WorldModelConfig())
    truth = track((3.0, 1.0), (-1.5, 0.2), 30)
    zs = noisy(truth, np.random.default_rng(1))
    for k, z in enumerate(zs):
        bf.predict(k * DT)
        bf.update(kind([z[0], z[1]]), SIGMA)
        assert bf.kf.x.shape == (4, 1)
        assert bf.P.shape == (4, 4)
        assert bf.x.shape == (4,)
    assert bf.confirmed


# ------------------------------------------------------------------ convergence


def test_converges_on_a_rolling_ball():
    truth = track((4.0, 1.0), (-2.0, 0.3), 60)
    zs = noisy(truth, np.random.default_rng(2))
    bf = BallFilter(WorldModelConfig())
    outcomes, xs, Ps = run(bf, zs)
    assert outcomes[0] == "started" and outcomes[1] == "accepted"
    assert bf.confirmed
    err = np.array(xs) - truth
    # after a second the velocity is far better than one finite difference (sqrt(2) * 0.05 /
    # 0.04 = 1.8 m/s per axis) and the position better than one detection (0.05 m)
    late = err[25:]
    assert np.sqrt(np.mean(late[:, 2:] ** 2)) < 0.15
    assert np.sqrt(np.mean(late[:, :2] ** 2)) < 0.03
    # the covariance shrinks, and the error at the end lies within it
    assert Ps[-1][2, 2] < Ps[2][2, 2] / 20
    assert np.all(np.abs(err[-1]) < 3.0 * np.sqrt(np.diag(Ps[-1])))


def test_detection_noise_grows_with_distance():
    from tribots.core.types import SensorFrame
    from worldmodel import WorldModel

    cfg = WorldModelConfig()
    for d in (1.0, 6.0):
        wm = WorldModel(cfg)
        wm.observe(SensorFrame(0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (d, 0.0)))
        sigma = 0.01 + 0.02 * d  # the numbers
        assert wm.ball.P[0, 0] == pytest.approx(sigma**2)


# ------------------------------------------------------------------ gating


def test_outliers_are_gated_and_change_nothing():
    truth = track((4.0, -1.0), (-2.5, 0.5), 50)
    zs = list(noisy(truth, np.random.default_rng(3)))
    bad = {12: (0.0, 5.0), 20: (-6.0, -2.0), 33: (truth[33, 0] + 1.0, truth[33, 1])}
    with_outliers = [bad.get(k, z) for k, z in enumerate(zs)]
    as_missed = [None if k in bad else z for k, z in enumerate(zs)]
    bf1, bf2 = BallFilter(WorldModelConfig()), BallFilter(WorldModelConfig())
    out1, xs1, _ = run(bf1, with_outliers)
    _, xs2, _ = run(bf2, as_missed)
    assert [out1[k] for k in bad] == ["gated"] * 3
    assert bf1.gated == 3 and bf1.confirmed and bf1.lost == 0
    # a gated detection is as if the camera had seen nothing
    np.testing.assert_array_equal(np.array(xs1), np.array(xs2))


def test_one_false_detection_never_makes_a_track():
    bf = BallFilter(WorldModelConfig())
    zs = [(7.0, -4.0)] + [None] * 20
    out, _, _ = run(bf, zs)
    assert out[0] == "started"
    assert not bf.confirmed


def test_false_first_detection_gives_way_to_the_ball():
    truth = track((3.0, 0.0), (-1.0, 0.0), 30)
    zs = list(noisy(truth, np.random.default_rng(4)))
    zs[0] = (-8.0, 5.0)  # a false detection first
    bf = BallFilter(WorldModelConfig())
    out, xs, _ = run(bf, zs)
    assert out[:3] == ["started", "started", "accepted"]
    assert bf.confirmed
    assert np.hypot(*(xs[-1][:2] - truth[-1, :2])) < 0.05


# ------------------------------------------------------------------ loss and recovery


def test_track_is_lost_after_n_missed_frames_and_restarts():
    cfg = WorldModelConfig(ball_lost_after=10)
    first = track((4.0, 0.0), (-2.0, 0.0), 20)
    second = track((-2.0, 3.0), (0.5, -1.5), 40)
    rng = np.random.default_rng(5)
    zs = list(noisy(first, rng)) + [None] * 10 + list(noisy(second, rng))
    bf = BallFilter(cfg)
    out, xs, Ps = run(bf, zs)
    assert out[20:29] == ["missed"] * 9 and out[29] == "lost"
    assert Ps[28][0, 0] > 2 * Ps[19][0, 0]  # coasting: the uncertainty grows
    assert out[30] == "started" and out[31] == "accepted"
    assert bf.lost == 1 and bf.started == 2 and bf.confirmed
    err = xs[-1] - second[-1]
    assert np.hypot(err[0], err[1]) < 0.05 and np.hypot(err[2], err[3]) < 0.2


def test_kicked_ball_is_reacquired():
    # the ball changes its velocity at once (a kick): the old track gates the new detections,
    # is dropped after ball_lost_after frames and a new one starts on the ball
    cfg = WorldModelConfig(ball_lost_after=5)
    before = track((3.0, 0.0), (-2.0, 0.0), 25)
    after = track(tuple(before[-1, :2]), (2.5, 1.0), 40)[1:]
    zs = noisy(np.vstack([before, after]), np.random.default_rng(6))
    bf = BallFilter(cfg)
    out, xs, _ = run(bf, zs)
    assert "lost" in out[25:35]
    assert bf.confirmed and bf.lost == 1
    err = xs[-1] - after[-1]
    assert np.hypot(err[0], err[1]) < 0.05 and np.hypot(err[2], err[3]) < 0.25


# ------------------------------------------------------------------ a stopped ball


def test_ball_at_rest_stays_at_rest():
    rng = np.random.default_rng(7)
    truth = np.tile([2.0, 1.0, 0.0, 0.0], (150, 1))  # 6 s at rest
    bf = BallFilter(WorldModelConfig())
    _, xs, _ = run(bf, noisy(truth, rng))
    speed = np.hypot(np.array(xs)[:, 2], np.array(xs)[:, 3])
    assert speed[25:].max() < 0.1 and speed[-25:].max() < 0.02
    assert np.hypot(*(xs[-1][:2] - truth[-1, :2])) < 0.03
    # predicted far ahead it barely moves (at most s^2 / (2 * 0.5)) and ends at rest
    x10, _ = bf.predicted(bf.t + 10.0)
    assert np.hypot(*(x10[:2] - xs[-1][:2])) < 0.01
    assert (x10[2], x10[3]) == (0.0, 0.0)


def test_rolling_ball_stops_and_does_not_roll_back():
    # 1 m/s stops after 2 s, 1 m further on; watch for 5 s
    truth = track((3.0, 0.0), (-1.0, 0.0), 125)
    bf = BallFilter(WorldModelConfig())
    _, xs, _ = run(bf, noisy(truth, np.random.default_rng(8)))
    xs = np.array(xs)
    stopped = xs[round(3.0 / DT) :]
    assert np.hypot(stopped[:, 2], stopped[:, 3]).max() < 0.1
    assert stopped[:, 2].max() < 0.03  # never rolls back (+x) noticeably
    assert abs(xs[-1, 0] - 2.0) < 0.03
    # the prediction past the stop is the stop point, at rest
    bf2 = BallFilter(WorldModelConfig())
    run(bf2, noisy(truth[:20], np.random.default_rng(9)))
    x, _ = bf2.predicted(bf2.t + 10.0)
    assert (x[2], x[3]) == (0.0, 0.0)
    assert abs(x[0] - 2.0) < 0.1


# ------------------------------------------------------------------ consistency


def test_nees_is_consistent():
    """Average NEES over independent runs at fixed frames lies in the chi-square bounds.

    The tracks follow the filter's own model: the rolling deceleration plus white
    acceleration of ``ball_accel_sigma``, fast enough never to stop, and the start velocity
    drawn from the track prior, so the filter is right about its errors and NEES ~ chi2(4).
    """
    cfg = WorldModelConfig(ball_accel_sigma=0.3)
    rng = np.random.default_rng(10)
    runs, frames, check = 100, 41, (20, 40)
    nees = np.zeros((runs, len(check)))
    sa = cfg.ball_accel_sigma
    for r in range(runs):
        while True:
            v = rng.normal(0.0, cfg.ball_init_speed_sigma, 2)
            if np.hypot(*v) > 1.5:
                break
        p = rng.uniform(-3, 3, 2)
        bf = BallFilter(cfg)
        x = np.array([*p, *v])
        for k in range(frames):
            if k:
                px, py, vx, vy = roll(*x, DT, DECEL)
                a = rng.normal(0.0, sa, 2)
                x = np.array([px, py, vx, vy]) + np.r_[0.5 * a * DT**2, a * DT]
            bf.predict(k * DT)
            bf.update(tuple(x[:2] + rng.normal(0.0, SIGMA, 2)), SIGMA)
            if k in check:
                e = bf.x - x
                nees[r, check.index(k)] = e @ np.linalg.solve(bf.P, e)
    lo, hi = chi2.ppf([0.005, 0.995], 4 * runs) / runs
    means = nees.mean(axis=0)
    assert np.all((lo <= means) & (means <= hi)), (means, lo, hi)
