"""The simulator side of the world model: noisy sensors with the issue's numbers, frames stamped
with the time their state was taken on every preset, and the truth as a ``WorldState``."""

import math

import numpy as np
import pytest

from sim import PRESETS, Episode, get_preset, make_cases, make_policy
from sim.sensors import NoiseModel, SensorModel, observation_time, sense
from sim.truth import world_state_from_row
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
from tribots.core.types import DriveCommand
from worldmodel import WorldModel, WorldModelConfig


def row(**kw) -> np.ndarray:
    s = np.zeros(STATE_SIZE)
    for k, v in kw.items():
        s[{"rx": RX, "ry": RY, "h": HEADING, "bx": BX, "by": BY, "bux": BUX, "s": BSPEED}[k]] = v
    return s


def test_truth_as_world_state():
    r = row(rx=1.0, ry=-2.0, h=0.5, bx=3.0, by=4.0, bux=0.6, s=2.0)
    r[BUY], r[RVX], r[RVY], r[OMEGA] = 0.8, 0.1, 0.2, 0.3
    ws = world_state_from_row(r, 1.25)
    assert ws.t == 1.25 and not ws.stale
    assert (ws.robot.x, ws.robot.y, ws.robot.heading) == (1.0, -2.0, 0.5)
    assert (ws.robot.vx, ws.robot.vy, ws.robot.omega) == (0.1, 0.2, 0.3)
    assert (ws.ball.x, ws.ball.y) == (3.0, 4.0)
    assert (ws.ball.vx, ws.ball.vy) == pytest.approx((1.2, 1.6))
    assert ws.robot_cov is None and ws.ball_cov is None


def test_noise_has_the_issues_numbers():
    n = 20_000
    sm = SensorModel(noisy=True, seed=1)
    r = row(bx=3.0, by=4.0)  # 5 m from the robot: sigma = 0.01 + 0.02 * 5 = 0.11 m
    frames = [sm.frame(r, k * 0.04) for k in range(n)]
    pose = np.array([f.robot_pose for f in frames])
    odo = np.array([f.odometry for f in frames])
    balls = [f.ball for f in frames if f.ball is not None]
    assert np.std(pose[:, :2]) == pytest.approx(0.02, rel=0.03)
    assert np.std(pose[:, 2]) == pytest.approx(math.radians(1.0), rel=0.03)
    assert np.std(odo[:, :2]) == pytest.approx(0.05, rel=0.03)
    assert 1.0 - len(balls) / n == pytest.approx(0.05, abs=0.005)
    b = np.array(balls) - [3.0, 4.0]
    far = np.hypot(b[:, 0], b[:, 1]) > 1.0  # false detections, anywhere on the field
    assert far.mean() == pytest.approx(0.01, abs=0.003)
    assert np.std(b[~far]) == pytest.approx(0.11, rel=0.03)
    assert [f.seq for f in frames[:3]] == [0, 1, 2]
    assert frames[7].t == pytest.approx(0.28)


def test_outliers_are_flagged():
    sm = SensorModel(noisy=True, seed=2, noise=NoiseModel(ball_miss=0.0, outlier=1.0))
    sm.frame(row(bx=1.0), 0.0)
    assert sm.last_outlier
    sm = SensorModel(noisy=True, seed=2, noise=NoiseModel(ball_miss=0.0, outlier=0.0))
    sm.frame(row(bx=1.0), 0.0)
    assert not sm.last_outlier


def test_frames_carry_the_time_their_state_was_taken():
    preset = get_preset("delay")
    ep = Episode(preset, make_cases(preset, 1, 1)[0])
    sm = SensorModel()
    states = [ep.state]
    f0 = sense(ep, sm)
    assert f0.t == 0.0
    ep.step(0.0, 0.0)
    states.append(ep.state)
    assert sense(ep, sm) is None  # cycle 1 sees the initial state again: nothing new
    ep.step(0.0, 0.0)
    f2 = sense(ep, sm)
    assert f2.t == pytest.approx(0.04) == observation_time(ep)
    assert f2.ball == (states[1][BX], states[1][BY])
    lattice = get_preset("lattice")
    ep = Episode(lattice, make_cases(lattice, 1, 1)[0])
    ep.step(0.0, 0.0)
    assert sense(ep, sm).t == pytest.approx(0.04)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_runs_noisy_through_the_world_model(name):
    preset = PRESETS[name]
    policy = make_policy("catch")
    cfg = WorldModelConfig.for_preset(preset)
    seen = tracked = 0
    err = []
    for i, start in enumerate(make_cases(preset, 4, 7)):
        ep = Episode(preset, start)
        policy.reset(preset, 1)
        sm = SensorModel(noisy=True, seed=i)
        wm = WorldModel(cfg)
        while not ep.done:
            t_now = ep.cycle * 0.04
            f = sense(ep, sm)
            if f is not None:
                wm.observe(f)
                seen += 1
                tracked += wm.ball.confirmed
                if wm.ball.confirmed:
                    obs = ep.observe()
                    err.append(np.hypot(wm.ball.x[0] - obs[BX], wm.ball.x[1] - obs[BY]))
            ws = wm.estimate(t_now)
            assert ws.t == pytest.approx(t_now + cfg.command_dead_time)
            acc = policy.act(ep.observe()[None, :], np.ones(1, dtype=bool), ep.cycle)
            wm.command_issued(DriveCommand(float(acc[0, 0]), float(acc[0, 1])), t_now)
            ep.step(float(acc[0, 0]), float(acc[0, 1]))
    assert tracked > 0.8 * seen
    assert np.sqrt(np.mean(np.square(err))) < 0.1
