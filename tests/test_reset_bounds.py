"""What a reset may ask of a simulator is bounded, so that its own controller cannot freeze or
silence it (issue 12, defect 7): a test set of 10^6 cases stalled the real-time loop for 2-3 s,
and a reset to the edge of the wire's range pushed the robot past ±100 m, after which no frame
could be sent."""

import math

import msgpack
import pytest

from drivers import protocol as P
from sim.presets import get_preset
from tribots.core.types import DriveCommand, SensorFrame
from tribots.evaluation.sim_server import SimBackend


def reset_bytes(**fields) -> bytes:
    return msgpack.packb({"v": P.PROTOCOL_VERSION, "type": "reset", "seq": 1, **fields})


def state(robot=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), ball=(2.0, 0.0, -1.0, 0.0)) -> dict:
    return {"state": {"robot": list(robot), "ball": list(ball)}}


def decode_reset(**fields) -> P.Reset:
    msg = P.decode(reset_bytes(**fields), accept=P.ROBOT_ACCEPTS)
    assert isinstance(msg, P.Reset)
    return msg


def refused(**fields) -> P.BadMessage:
    with pytest.raises(P.BadMessage) as info:
        decode_reset(**fields)
    return info.value


def test_a_case_of_the_standard_set_size_is_taken_and_one_more_refused() -> None:
    n = P.CASE_COUNT_MAX
    assert n == 50_000  # the standard test set
    r = decode_reset(case={"seed": 2006, "count": n, "index": n - 1})
    assert r.case == P.CaseRef(2006, n, n - 1)
    assert refused(case={"seed": 2006, "count": n + 1, "index": 0}).reason == "range"
    assert refused(case={"seed": 2006, "count": 10**6, "index": 0}).reason == "range"


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_positions_up_to_the_reset_limit_are_taken_and_beyond_refused(axis, sign) -> None:
    lim = P.RESET_POS_MAX
    for body in ("robot", "ball"):
        for x, ok in ((sign * lim, True), (sign * lim * 1.0001, False)):
            robot = [0.0] * 6
            ball = [2.0, 0.0, -1.0, 0.0]
            (robot if body == "robot" else ball)[axis] = x
            if ok:
                assert decode_reset(**state(robot, ball)).state is not None
            else:
                assert refused(**state(robot, ball)).reason == "range"


@pytest.mark.parametrize("vx,vy", [(3.0, 4.0), (-3.0, -4.0), (0.0, -5.0), (5.0, 0.0)])
def test_speeds_up_to_the_reset_limit_are_taken_and_beyond_refused(vx, vy) -> None:
    """The limit is on the norm: (3, 4) is 5 m/s, taken; 1% more is refused, both signs."""
    assert math.hypot(vx, vy) == P.RESET_SPEED_MAX
    over = (vx * 1.01, vy * 1.01)
    assert decode_reset(**state(robot=(0, 0, 0, vx, vy, 0))).state is not None
    assert decode_reset(**state(ball=(2, 0, vx, vy))).state is not None
    for what, fields in (
        ("robot", state(robot=(0, 0, 0, *over, 0))),
        ("ball", state(ball=(2, 0, *over))),
    ):
        e = refused(**fields)
        assert e.reason == "range" and what in str(e)
    # inside the box of the per-axis limits, over the norm: refused by the speed itself
    assert "robot speed" in str(refused(**state(robot=(0, 0, 0, 4.0, 4.0, 0))))
    assert "ball speed" in str(refused(**state(ball=(2, 0, -4.0, 4.0))))


def test_the_worst_reset_stays_within_the_wire_for_a_whole_episode() -> None:
    """Robot and ball at the corner of the reset range, both moving outwards as fast as a
    reset allows, the robot accelerating outwards all episode: every frame still encodes."""
    lim, v = P.RESET_POS_MAX, P.RESET_SPEED_MAX / math.sqrt(2.0)
    backend = SimBackend(get_preset("lattice"))
    msg = decode_reset(**state(robot=(lim, lim, 0.0, v, v, 0.0), ball=(lim, -lim, v, -v)))
    backend.reset(msg)
    frames = 0
    while True:
        r = backend.read(truth=True)
        sensor = SensorFrame(frames, r.t, r.robot_pose, r.odometry, r.ball)
        P.encode(P.Frame(sensor, -1, r.episode, r.truth))  # raises if anything left the range
        frames += 1
        if r.episode.outcome != "running":
            break
        backend.step(DriveCommand(4.0, 4.0))
    assert r.episode.outcome == "timeout" and frames > 70
    x, y = r.truth.robot[:2]
    bx, by = r.truth.ball[:2]
    assert max(abs(x), abs(y), abs(bx), abs(by)) < P.POS_MAX


def test_a_reset_with_both_state_and_case_is_answered_with_bad_reset() -> None:
    import time

    import zmq

    from drivers.conformance.client import RawLink
    from drivers.robot.bridge import Bridge

    b = Bridge(SimBackend(get_preset("lattice")), "tcp://127.0.0.1:*", mode="lockstep")
    ctx = zmq.Context()
    link = RawLink(ctx, b.open(), None)
    try:
        link.hello()
        end = time.monotonic() + 5.0
        both = reset_bytes(**state(), case={"seed": 1, "count": 10, "index": 0})
        sent = False
        errors: list[P.Error] = []
        while time.monotonic() < end and not errors:
            b.run(max_seconds=0.01)
            link.pump(0.0)
            if link.last_frame is not None and not sent:
                sent = link.raw(both)
            errors = [m for _, m in link.log if isinstance(m, P.Error)]
        assert errors and errors[0].code == "bad_reset" and errors[0].ref_seq == 1
        assert "not both" in errors[0].message
        assert b.drops.total == 0  # answered, not dropped as a bad message
    finally:
        link.close()
        ctx.term()
        b.close()
