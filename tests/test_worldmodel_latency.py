"""Latency compensation: estimates refer to the time the next command takes effect, and the
robot moves there under the commands already issued but not yet acting.

On the ``delay`` preset (spec): a controller at cycle t sees the state of cycle t - 1 (40 ms
old) and its command acts from cycle t + 3 (120 ms later), so an estimate made at time T must
match the true state at T + 0.12, which the simulator reaches three cycles on.
"""

import math

import numpy as np
import pytest

from sim import Episode, get_preset, make_cases, make_policy
from sim.sensors import SensorModel, sense
from tribots.core.model import wrap_angle
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, RVX, RVY, RX, RY
from tribots.core.types import DriveCommand, SensorFrame
from worldmodel import WorldModel, WorldModelConfig

AT_REST = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def frame(seq, t, pose=(0.0, 0.0, 0.0), odo=(0.0, 0.0, 0.0), ball=None):
    return SensorFrame(seq, t, pose, odo, ball)


def test_config_for_the_delay_preset():
    cfg = WorldModelConfig.for_preset(get_preset("delay"))
    assert cfg.observation_age == pytest.approx(0.04)
    assert cfg.command_dead_time == pytest.approx(0.12)
    assert cfg.v_max == 2.5
    lattice = WorldModelConfig.for_preset(get_preset("lattice"))
    assert (lattice.observation_age, lattice.command_dead_time) == (0.0, 0.0)


def test_estimate_is_for_the_time_the_command_acts():
    wm = WorldModel(WorldModelConfig(observation_age=0.04, command_dead_time=0.12))
    wm.observe(frame(0, 1.0))
    ws = wm.estimate()  # now = frame time + observation age
    assert ws.t == pytest.approx(1.16)
    assert ws.info["horizon"] == pytest.approx(0.16)
    assert wm.estimate(1.1).t == pytest.approx(1.22)


def test_robot_moves_with_the_commands_issued_but_not_acting_yet():
    # worked by hand with the spec's steps: v += a * 0.01, then p += v * 0.01
    wm = WorldModel(WorldModelConfig(command_dead_time=0.12))
    wm.observe(frame(0, 0.0))
    ws = wm.estimate(0.0)
    assert ws.t == pytest.approx(0.12)
    assert (ws.robot.x, ws.robot.vx) == (0.0, 0.0)
    wm.command_issued(DriveCommand(4.0, 0.0), 0.0)  # acts from 0.12
    assert wm.estimate(0.0).robot.vx == 0.0  # it has not acted by 0.12
    wm.observe(frame(1, 0.04))  # the robot is still at rest
    ws = wm.estimate(0.04)  # at 0.16: one cycle of 4 m/s^2
    assert ws.robot.vx == pytest.approx(0.16)
    assert ws.robot.x == pytest.approx(0.01 * (0.04 + 0.08 + 0.12 + 0.16))
    wm.command_issued(DriveCommand(0.0, 4.0), 0.04)  # acts from 0.16
    ws = wm.estimate(0.08)  # at 0.20, still from the frame of 0.04
    assert (ws.robot.vx, ws.robot.vy) == pytest.approx((0.16, 0.16))
    assert ws.robot.x == pytest.approx(0.004 + 0.16 * 0.04)
    assert ws.robot.y == pytest.approx(0.004)
    # the uncertainty of a prediction grows with its horizon
    assert ws.robot_cov[0, 0] > wm.estimate(0.04).robot_cov[0, 0]


def test_ball_is_predicted_with_its_deceleration():
    wm = WorldModel(WorldModelConfig(observation_age=0.04, command_dead_time=0.12))
    # exact detections of a ball rolling at 2 m/s along -x, slowing at 0.5 m/s^2
    for k in range(60):
        t = k * 0.04
        wm.observe(frame(k, t, ball=(4.0 - 2.0 * t + 0.25 * t * t, 0.0)))
    ws = wm.estimate()
    t = 59 * 0.04 + 0.16
    assert ws.ball.x == pytest.approx(4.0 - 2.0 * t + 0.25 * t * t, abs=0.005)
    assert ws.ball.vx == pytest.approx(-2.0 + 0.5 * t, abs=0.02)


def _delay_run(seed: int, tell_commands: bool):
    """Estimates and the truth at their times over one noise-free ``delay`` episode."""
    preset = get_preset("delay")
    policy = make_policy("catch")
    policy.reset(preset, 1)
    ep = Episode(preset, make_cases(preset, 1, seed)[0])
    sensors = SensorModel(noisy=False)
    wm = WorldModel(WorldModelConfig.for_preset(preset))
    truth, pending = {}, []
    while not ep.done:
        t_now = ep.cycle * 0.04
        truth[ep.cycle] = ep.state
        f = sense(ep, sensors)
        if f is not None:
            wm.observe(f)
        ws = wm.estimate(t_now)
        pending.append((ep.cycle, round(ws.t / 0.04), ws, ep.observe()))
        acc = policy.act(ep.observe()[None, :], np.ones(1, dtype=bool), ep.cycle)
        if tell_commands:
            wm.command_issued(DriveCommand(float(acc[0, 0]), float(acc[0, 1])), t_now)
        ep.step(float(acc[0, 0]), float(acc[0, 1]))
    last = ep.cycle if ep.outcome == "timeout" else ep.cycle - 1  # a touch ends mid-cycle
    return [(c, ws, truth[k], seen) for c, k, ws, seen in pending if k <= last and k in truth]


@pytest.mark.parametrize("seed", [4, 9, 16])
def test_prediction_to_command_time_on_the_delay_preset(seed):
    rows = _delay_run(seed, tell_commands=True)
    assert len(rows) > 40
    for c, ws, row, _seen in rows:
        assert ws.t == pytest.approx((c + 3) * 0.04)
        # the robot's motion is known exactly: the commands acting until then were issued
        assert ws.robot.x == pytest.approx(row[RX], abs=1e-6)
        assert ws.robot.y == pytest.approx(row[RY], abs=1e-6)
        assert ws.robot.vx == pytest.approx(row[RVX], abs=1e-6)
        assert ws.robot.vy == pytest.approx(row[RVY], abs=1e-6)
        if c >= 15:
            assert abs(wrap_angle(ws.robot.heading - row[HEADING])) < math.radians(3.0)
            ball = np.array([row[BX], row[BY]])
            got = np.array([ws.ball.x, ws.ball.y])
            assert np.hypot(*(got - ball)) < 0.01
            s = row[BSPEED]
            assert ws.ball.vx == pytest.approx(row[BUX] * s, abs=0.05)
            assert ws.ball.vy == pytest.approx(row[BUY] * s, abs=0.05)


def test_without_the_issued_commands_the_prediction_is_off():
    told = _delay_run(4, tell_commands=True)
    blind = _delay_run(4, tell_commands=False)

    def err(rows):
        return max(math.hypot(ws.robot.x - r[RX], ws.robot.y - r[RY]) for _, ws, r, _ in rows)

    assert err(told) < 1e-6
    assert err(blind) > 0.01
    # and the raw observation, 160 ms behind the command time, is further off still
    raw = max(math.hypot(s[RX] - r[RX], s[RY] - r[RY]) for _, _, r, s in told)
    assert raw > 0.1
