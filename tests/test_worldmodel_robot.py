"""Robot filter on synthetic motion: fusion beats either sensor, the heading wraps, the
commands are the known input (zero until the first acts, clipped as the drive clips them).

The truth is integrated with the spec's rule: each 0.01 s step ``v += a dt`` (speed clipped to
v_max), then ``p += v dt``.
"""

import math

import numpy as np
import pytest

from tribots.core.model import wrap_angle
from tribots.core.types import DriveCommand
from worldmodel import CommandLog, RobotFilter, WorldModelConfig
from worldmodel.propagate import propagate

DT = 0.04


def commands(k: int) -> tuple[float, float]:
    """A changing command: 1 s pieces of full acceleration in turning directions."""
    ang = 0.9 * (k // 25)
    return 4.0 * math.cos(ang), 4.0 * math.sin(ang)


def truth_run(n, v_max=2.5, w=0.0, h0=0.0):
    """States (x, y, h, vx, vy, w) at k * DT under ``commands``; heading turns at rate w."""
    x = y = vx = vy = 0.0
    h = h0
    out = []
    for k in range(n):
        out.append((x, y, h, vx, vy, w))
        ax, ay = commands(k)
        for _ in range(4):
            vx, vy = vx + ax * 0.01, vy + ay * 0.01
            v = math.hypot(vx, vy)
            if v > v_max:
                vx, vy = vx * v_max / v, vy * v_max / v
            x, y = x + vx * 0.01, y + vy * 0.01
            h = wrap_angle(h + w * 0.01)
    return np.array(out)


def filter_run(truth, cfg, rng, pose_every=1):
    log = CommandLog(cfg)
    rf = RobotFilter(cfg)
    est = []
    for k, s in enumerate(truth):
        t = k * DT
        pose = (
            (
                s[0] + rng.normal(0, cfg.pose_sigma),
                s[1] + rng.normal(0, cfg.pose_sigma),
                s[2] + rng.normal(0, cfg.heading_sigma),
            )
            if k % pose_every == 0
            else None
        )
        odo = (s[3] + rng.normal(0, cfg.odometry_sigma), s[4] + rng.normal(0, cfg.odometry_sigma))
        odo = (*odo, s[5] + rng.normal(0, cfg.odometry_omega_sigma))
        if not rf.ready:
            rf.start(t, pose, odo)
        else:
            rf.predict(t, log)
            rf.update(pose, odo)
        est.append((list(rf.s), [list(rf.Px), list(rf.Py), list(rf.Ph)]))
        log.add(DriveCommand(*commands(k)), t)
    return est


def test_fusion_beats_both_sensors():
    cfg = WorldModelConfig(v_max=2.5)
    truth = truth_run(150)
    est = filter_run(truth, cfg, np.random.default_rng(1))
    s = np.array([e[0] for e in est])
    pos = np.sqrt(np.mean(np.sum((s[10:, :2] - truth[10:, :2]) ** 2, axis=1)))
    vel = np.sqrt(np.mean(np.sum((s[10:, 3:5] - truth[10:, 3:5]) ** 2, axis=1)))
    # raw: 0.02 m per axis (0.028 m in the plane), 0.05 m/s per axis (0.071 m/s)
    assert pos < 0.6 * 0.02 * math.sqrt(2)
    assert vel < 0.6 * 0.05 * math.sqrt(2)


def test_robot_covariance_is_consistent():
    """NEES of (x, vx) and (y, vy) averaged over the run is near its 2 degrees of freedom."""
    cfg = WorldModelConfig(v_max=2.5)
    truth = truth_run(200)
    nees = []
    for seed in range(5):
        for (s, (Px, Py, _)), t in zip(
            filter_run(truth, cfg, np.random.default_rng(seed)), truth, strict=True
        ):
            for P, e in ((Px, (s[0] - t[0], s[3] - t[3])), (Py, (s[1] - t[1], s[4] - t[4]))):
                M = np.array([[P[0], P[1]], [P[1], P[2]]])
                nees.append(np.array(e) @ np.linalg.solve(M, e))
    # the true accelerations are exactly the commanded ones, so the filter's process noise
    # makes it somewhat conservative; overconfidence would show as a mean above 2
    assert 1.0 < np.mean(nees) < 2.3


def test_heading_wraps_through_pi():
    cfg = WorldModelConfig(v_max=2.5)
    truth = truth_run(120, w=2.0, h0=2.5)  # passes +pi after ~0.3 s, and again later
    est = filter_run(truth, cfg, np.random.default_rng(2))
    h = np.array([e[0][2] for e in est])
    assert np.all((-math.pi <= h) & (h < math.pi))
    err = np.array([wrap_angle(a - b) for a, b in zip(h, truth[:, 2], strict=True)])
    assert np.abs(err).max() < math.radians(3.0)
    assert abs(np.mean([e[0][5] for e in est[10:]]) - 2.0) < 0.02


def test_odometry_alone_keeps_velocity_and_grows_position_uncertainty():
    cfg = WorldModelConfig(v_max=2.5)
    truth = truth_run(60)
    est = filter_run(truth, cfg, np.random.default_rng(3), pose_every=1000)  # only the first
    Px = [e[1][0][0] for e in est]
    assert all(b > a for a, b in zip(Px[1:], Px[2:], strict=False))
    assert Px[-1] > 1.5 * Px[1]
    s = np.array([e[0] for e in est])
    assert np.abs(s[-1, 3:5] - truth[-1, 3:5]).max() < 0.1


def test_no_acceleration_before_the_first_command_acts():
    cfg = WorldModelConfig(command_dead_time=0.12)
    log = CommandLog(cfg)
    log.add(DriveCommand(4.0, 0.0), 0.0)
    s = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    # until 0.12 the robot coasts at 1 m/s
    assert propagate(s, 0.0, 0.12, log, None)[:5] == pytest.approx([0.12, 0.0, 0.0, 1.0, 0.0])
    # then 4 m/s^2 for 0.04 s: v = 1.16, the 4 steps of 0.01 s add 0.01 * (1.04 + ... + 1.16)
    out = propagate(s, 0.0, 0.16, log, None)
    assert out[3] == pytest.approx(1.16)
    assert out[0] == pytest.approx(0.12 + 0.01 * (1.04 + 1.08 + 1.12 + 1.16))


def test_commands_are_clipped_and_speed_limited_like_the_drive():
    cfg = WorldModelConfig(v_max=2.5)
    log = CommandLog(cfg)
    log.add(DriveCommand(30.0, 40.0), 0.0)  # 50 m/s^2 -> 4 m/s^2 along (0.6, 0.8)
    out = propagate([0.0] * 6, 0.0, 0.04, log, None)
    assert out[3:5] == pytest.approx([0.16 * 0.6, 0.16 * 0.8])
    out = propagate([0.0] * 6, 0.0, 2.0, log, None)
    assert math.hypot(out[3], out[4]) == pytest.approx(2.5)


def test_brake_stops_without_reversing():
    cfg = WorldModelConfig(v_max=2.5)
    log = CommandLog(cfg)
    log.add(DriveCommand.stop(), 0.0)
    out = propagate([0.0, 0.0, 0.0, 1.0, -1.0, 0.0], 0.0, 1.0, log, None)
    assert out[3:5] == [0.0, 0.0]
    # sqrt(2) m/s at 4 m/s^2 stops within 0.36 s, having gone about 0.25 m
    assert 0.2 < math.hypot(out[0], out[1]) < 0.3
