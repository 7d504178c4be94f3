"""Bad input never crashes the world model: it is dropped, counted in ``WorldState.info``,
and leaves the estimate as it was."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tribots.core.types import DriveCommand, SensorFrame
from worldmodel import WorldModel, WorldModelConfig

NAN, INF = math.nan, math.inf


def good(seq, t, x=0.0, ball=(2.0, 1.0)):
    return SensorFrame(seq, t, (x, 0.0, 0.0), (0.0, 0.0, 0.0), ball)


def started() -> WorldModel:
    wm = WorldModel(WorldModelConfig())
    for k in range(5):
        assert wm.observe(good(k, k * 0.04))
    return wm


def same_estimate(a, b):
    assert a.robot == b.robot and a.ball == b.ball
    np.testing.assert_array_equal(a.robot_cov, b.robot_cov)
    np.testing.assert_array_equal(a.ball_cov, b.ball_cov)


def test_before_any_frame_the_estimate_is_stale():
    ws = WorldModel().estimate(0.0)
    assert ws.stale and ws.ball is None and ws.robot_cov is None
    assert WorldModel().estimate().stale  # no time at all


def test_non_finite_values_are_dropped():
    wm = started()
    before = wm.estimate(0.16)
    bad = [
        SensorFrame(5, 0.2, (NAN, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, 1.0)),
        SensorFrame(6, 0.2, (0.0, 0.0, 0.0), (INF, 0.0, 0.0), (2.0, 1.0)),
        SensorFrame(7, 0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, NAN)),
        SensorFrame(8, NAN, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
        SensorFrame(9, 0.2, (0.0, 0.0, -INF), (0.0, 0.0, 0.0), None),
    ]
    for f in bad:
        assert not wm.observe(f)
    ws = wm.estimate(0.16)
    assert ws.info["dropped_nonfinite"] == 5
    same_estimate(ws, before)


def test_old_frames_and_repeated_sequence_numbers_are_dropped():
    wm = started()  # last frame: seq 4 at 0.16
    before = wm.estimate(0.16)
    assert not wm.observe(good(5, 0.12, x=1.0))  # from the past
    assert not wm.observe(good(6, 0.16, x=1.0))  # same time again
    assert not wm.observe(good(4, 0.20, x=1.0))  # repeated seq
    assert not wm.observe(good(2, 0.24, x=1.0))  # seq going back
    ws = wm.estimate(0.16)
    assert ws.info["dropped_old"] == 2
    assert ws.info["dropped_duplicate_seq"] == 2
    same_estimate(ws, before)
    assert wm.observe(good(9, 0.20))  # a gap: frames 5..8 lost on the way
    assert wm.estimate().info["frames_lost"] == 4


def test_malformed_frames_are_dropped():
    wm = started()
    bad = [
        SensorFrame(5, 0.2, (0.0, 0.0), (0.0, 0.0, 0.0), None),  # pose too short
        SensorFrame(6, 0.2, (0.0, 0.0, 0.0), None, None),  # no odometry
        SensorFrame(7, 0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 2.0, 3.0)),
        SensorFrame("x", 0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
        SensorFrame(8, "soon", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
        SensorFrame(9, 0.2, ("a", 0.0, 0.0), (0.0, 0.0, 0.0), None),
        None,
    ]
    for f in bad:
        assert not wm.observe(f)
    assert wm.estimate().info["dropped_malformed"] == len(bad)


def test_absurd_values_are_dropped():
    wm = started()
    assert not wm.observe(good(5, 0.2, x=1e300))
    assert not wm.observe(good(6, 0.2, ball=(1e7, 0.0)))
    assert not wm.observe(good(7, 1e300))
    assert wm.estimate().info["dropped_nonfinite"] == 3


def test_huge_commands_keep_their_direction():
    wm = WorldModel(WorldModelConfig())
    wm.command_issued(DriveCommand(1e308, 1e308), 0.0)
    _, ax, ay, _ = wm.commands.segments(0.0, 0.04)[0]
    assert (ax, ay) == pytest.approx((4.0 / math.sqrt(2), 4.0 / math.sqrt(2)))


def test_long_silences_and_far_horizons_stay_cheap_and_finite():
    # integrating 1e5 s in 0.01 s steps would never return: past max_horizon the model coasts
    wm = WorldModel(WorldModelConfig(command_dead_time=0.12, v_max=2.5))
    for k in range(10):
        wm.observe(good(k, k * 0.04, x=0.01 * k))
        wm.command_issued(DriveCommand(4.0, 0.0), k * 0.04)
    assert wm.ball.confirmed
    ws = wm.estimate(1e5)
    assert ws.stale and math.isfinite(ws.robot.x) and math.isfinite(ws.ball.x)
    for k in range(2000):  # commands keep coming, frames do not
        wm.command_issued(DriveCommand(0.0, 4.0), 1.0 + k * 0.04)
    assert len(wm.commands.t_effect) == wm.cfg.max_commands
    assert wm.observe(good(10, 1e5))
    ws = wm.estimate()
    assert not ws.stale and math.isfinite(ws.robot.x)


def test_bad_commands_are_dropped():
    wm = started()
    assert wm.command_issued(DriveCommand(1.0, 0.0), 0.2)
    assert not wm.command_issued(DriveCommand(NAN, 0.0), 0.24)
    assert not wm.command_issued(DriveCommand(0.0, INF), 0.24)
    assert not wm.command_issued(DriveCommand(1.0, 0.0), 0.1)  # before the last one
    assert not wm.command_issued(DriveCommand(1.0, 0.0), NAN)
    assert not wm.command_issued(None, 0.3)
    info = wm.estimate().info
    assert (info["commands"], info["commands_dropped"]) == (1, 5)


def test_stopped_motors_and_silence_make_the_estimate_stale():
    wm = started()
    assert not wm.estimate(0.16).stale
    assert wm.estimate(0.16 + 0.3).stale  # nothing heard for 0.3 s
    wm.observe(SensorFrame(5, 0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None, motors_stopped=True))
    assert wm.estimate(0.2).stale


def test_frames_without_pose_keep_the_robot_on_odometry():
    wm = started()
    var_x = wm.estimate().robot_cov[0, 0]
    for k in range(5, 30):
        wm.observe(SensorFrame(k, k * 0.04, None, (1.0, 0.0, 0.0), None))
    ws = wm.estimate()
    assert ws.info["no_pose"] == 25
    assert abs(ws.robot.vx - 1.0) < 0.05
    assert ws.robot_cov[0, 0] > 1.5 * var_x  # the position drifts without a pose


finite = st.floats(-20, 20)
anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5))


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(-3, 30),
            st.one_of(st.floats(-1, 3), st.just(NAN)),
            st.one_of(st.none(), st.tuples(anything, anything, anything), st.tuples(finite)),
            st.one_of(st.tuples(anything, anything, anything), st.tuples(finite, finite)),
            st.one_of(st.none(), st.tuples(anything, anything), st.tuples(finite, finite)),
            st.tuples(anything, anything),
        ),
        max_size=30,
    )
)
def test_fuzzed_frames_and_commands_never_raise(items):
    wm = WorldModel(WorldModelConfig(command_dead_time=0.12, v_max=2.5))
    for seq, t, pose, odo, ball, (ax, ay) in items:
        wm.observe(SensorFrame(seq, t, pose, odo, ball))
        ws = wm.estimate()
        if ws.robot_cov is not None:
            assert np.all(np.isfinite(ws.robot_cov)) and math.isfinite(ws.robot.x)
        if ws.ball is not None:
            assert np.all(np.isfinite(ws.ball_cov)) and math.isfinite(ws.ball.x)
        wm.command_issued(DriveCommand(ax, ay), t)
    ws = wm.estimate()
    accepted = ws.info["frames"]
    dropped = sum(v for k, v in ws.info.items() if k.startswith("dropped_"))
    assert accepted + dropped == len(items)
