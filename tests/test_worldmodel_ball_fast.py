"""The ball filter's shortcuts around filterpy change nothing in its results.

The detection is handed to ``KalmanFilter.update`` as its own deep copy with ``H`` given, the
2x2 inverse goes into a buffer, F and Q come from a cache shared by all filters (read-only).
A plain filterpy filter fed the same numbers the old way (a new column, no ``H``, a new
inverse per call, ``F @ P @ F.T``) must agree to the bit.
"""

import copy

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from worldmodel import BallFilter, WorldModelConfig, roll
from worldmodel.ball import _H, process_noise, transition


def _old_inv2(S):
    (a, b), (c, d) = S.tolist()
    det = a * d - b * c
    return np.array([[d / det, -b / det], [-c / det, a / det]])


def _reference(cfg, z0, sigma):
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.H = _H.copy()
    kf.B = np.eye(4)
    kf.inv = _old_inv2
    r, s2 = sigma * sigma, cfg.ball_init_speed_sigma**2
    kf.x = np.array([[z0[0]], [z0[1]], [0.0], [0.0]])
    kf.P = np.diag([r, r, s2, s2])
    return kf


def test_ball_filter_matches_plain_filterpy_to_the_bit():
    cfg = WorldModelConfig(ball_confirm_after=1, ball_gate=1e9)  # every detection is used
    rng = np.random.default_rng(3)
    bf = BallFilter(cfg)
    t, sigma = 0.0, 0.03
    z = (1.0, 2.0)
    bf.predict(t)
    bf.update(z, sigma)
    ref = _reference(cfg, z, sigma)
    pos, vel = np.array(z), np.array([1.5, -0.7])
    for k in range(300):
        t_next = t + float(rng.choice([0.04, 0.08, rng.uniform(0.01, 0.2)]))
        dt = t_next - t  # what the filter sees
        t = t_next
        pos = pos + vel * dt
        z = tuple((pos + rng.normal(0.0, sigma, 2)).tolist())
        sigma = float(rng.uniform(0.01, 0.08))
        # the reference, the old way
        px, py, vx, vy = ref.x[:, 0].tolist()
        nx, ny, nvx, nvy = roll(px, py, vx, vy, dt, cfg.ball_decel)
        u = np.array([[nx - (px + vx * dt)], [ny - (py + vy * dt)], [nvx - vx], [nvy - vy]])
        ref.F = transition(round(dt, 9))
        ref.Q = process_noise(round(dt, 9), cfg.ball_accel_sigma)
        ref.predict(u=u)
        ref.R = np.eye(2) * (sigma * sigma)
        ref.update(np.array([[z[0]], [z[1]]]))
        # the filter
        bf.predict(t)
        assert bf.update(z, sigma) == "accepted"
        assert type(bf.kf.x) is np.ndarray and type(bf.kf.P) is np.ndarray
        assert type(bf.kf.y) is np.ndarray and type(bf.kf.K) is np.ndarray
        assert np.array_equal(bf.kf.x, ref.x) and np.array_equal(bf.kf.P, ref.P), k
        # the forward prediction
        h = float(rng.choice([0.0, 0.16, 0.5]))
        x_pred, P_pred = bf.predicted(t + h)
        h = (t + h) - t  # what the filter sees
        if h > 0.0:
            F = transition(round(h, 9))
            P_want = F @ ref.P @ F.T + process_noise(round(h, 9), cfg.ball_accel_sigma)
            x_want = roll(*ref.x[:, 0].tolist(), h, cfg.ball_decel)
        else:
            P_want, x_want = ref.P, ref.x[:, 0]
        assert np.array_equal(x_pred, np.array(x_want)) and np.array_equal(P_pred, P_want)


def test_the_kept_detection_is_the_measurement_and_stays_put():
    cfg = WorldModelConfig(ball_confirm_after=1)
    bf = BallFilter(cfg)
    bf.predict(0.0)
    bf.update((1.0, 2.0), 0.02)
    bf.predict(0.04)
    bf.update((1.01, 2.0), 0.02)
    z = bf.kf.z
    assert z.tolist() == [[1.01], [2.0]]
    assert copy.deepcopy(z) is z  # why filterpy's deepcopy costs nothing
    bf.predict(0.08)
    bf.update((1.02, 2.01), 0.02)
    assert z.tolist() == [[1.01], [2.0]]  # a new column each time, the old one untouched
    assert bf.kf.z.tolist() == [[1.02], [2.01]]


def test_shared_matrices_are_read_only():
    bf = BallFilter(WorldModelConfig())
    F, Q = bf._matrices(0.04)
    assert bf._matrices(0.04 + 1e-12)[0] is F  # frame times a few ulps off share them
    assert BallFilter(WorldModelConfig())._matrices(0.04)[0] is F
    with pytest.raises(ValueError):
        F[0, 2] = 1.0
    with pytest.raises(ValueError):
        Q[0, 0] = 1.0
    other = BallFilter(WorldModelConfig(ball_accel_sigma=0.5))._matrices(0.04)[1]
    assert not np.array_equal(other, Q)
