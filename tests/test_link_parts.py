"""The link's parts without sockets: endpoint rules and keys, the watchdog, wheel kinematics and
the motor-board backend, the crash-safe log and replay, the simulator backend."""

import math
import os

import msgpack
import numpy as np
import pytest

from drivers import protocol as P
from drivers.client import Driver
from drivers.record import LogError, Recorder, read_log
from drivers.replay import command_delta, replay
from drivers.robot.hardware import (
    FixedLocalisation,
    HardwareBackend,
    RecordingMotorBoard,
    ThreeWheelKinematics,
)
from drivers.robot.watchdog import MotorWatchdog
from drivers.security import (
    KeyFileError,
    check_bind_endpoint,
    generate_keys,
    is_loopback,
    load_client_keys,
    load_server_keys,
)
from drivers.steps import DriveAtBall, Hold, Smoothed
from tribots.core.types import DriveCommand, SensorFrame

# ------------------------------------------------------------------ endpoints and keys


@pytest.mark.parametrize(
    "endpoint,loopback",
    [
        ("tcp://127.0.0.1:5555", True),
        ("tcp://127.0.0.1:*", True),
        ("tcp://127.3.2.1:5555", True),
        ("tcp://localhost:5555", True),
        ("tcp://[::1]:5555", True),
        ("ipc:///tmp/x.sock", True),
        ("inproc://link", True),
        ("tcp://0.0.0.0:5555", False),
        ("tcp://*:5555", False),
        ("tcp://eth0:5555", False),
        ("tcp://192.168.1.10:5555", False),
        ("tcp://[::]:5555", False),
        ("tcp://robot.local:5555", False),
        ("tcp://127.0.0.1:5555;10.0.0.1:5555", False),
        ("udp://127.0.0.1:5555", False),
    ],
)
def test_only_loopback_endpoints_bind_by_default(endpoint, loopback):
    assert is_loopback(endpoint) is loopback
    if loopback:
        assert check_bind_endpoint(endpoint) == endpoint
    else:
        with pytest.raises(ValueError):
            check_bind_endpoint(endpoint)


def test_remote_bind_needs_to_be_asked_for():
    assert check_bind_endpoint("tcp://0.0.0.0:5555", allow_remote=True)
    with pytest.raises(ValueError, match="must be"):
        check_bind_endpoint("udp://0.0.0.0:5555", allow_remote=True)


def test_keys_generate_load_and_refuse_overwrite(tmp_path):
    d = tmp_path / "keys"
    paths = generate_keys(d)
    assert oct(os.stat(paths["server_secret"]).st_mode & 0o777) == "0o600"
    server, client = load_server_keys(d), load_client_keys(d)
    assert client.server_public == server.public and len(server.secret) == 40
    assert (d / "authorized" / "controller.key").read_bytes()
    with pytest.raises(KeyFileError, match="exists"):
        generate_keys(d)
    again = generate_keys(d, force=True)
    assert load_client_keys(d).public != client.public and again
    with pytest.raises(KeyFileError, match="not found"):
        load_client_keys(tmp_path / "nothing")
    (d / "authorized" / "controller.key").unlink()
    with pytest.raises(KeyFileError, match="no public keys"):
        load_server_keys(d)


# ------------------------------------------------------------------ watchdog


def test_watchdog_fires_once_per_silence_and_restarts_on_a_command():
    w = MotorWatchdog(0.1)
    assert w.stopped and w.deadline() is None and not w.check(100.0)
    assert w.feed(0.0) is True and not w.stopped
    assert not w.check(0.0999)
    assert w.feed(0.05) is False  # feeding a running watchdog restarts the clock
    assert not w.check(0.1499)
    assert w.check(0.1501) and w.stopped and w.trips == 1
    assert not w.check(0.3)  # fires once
    assert w.feed(0.4) is True and w.check(0.5) and w.trips == 2


class FakeClock:
    """A clock that moves only when the test sets it."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_the_link_is_stale_after_100ms_of_silence_and_not_before():
    """The staleness limit at its boundary, on a fake clock: 99 ms after the last message the
    link is fresh, 101 ms after it stale (a limit 20% off either way fails this)."""
    clock = FakeClock()
    d = Driver("tcp://127.0.0.1:1", clock=clock)  # never opened: messages are handed in
    assert d.stale  # no session yet
    t0 = clock.t
    d._handle(P.encode(P.Welcome(1, "fake", "robot", "realtime")))
    for dt, stale in ((0.0, False), (0.099, False), (0.101, True), (0.5, True)):
        clock.t = t0 + dt
        assert d.stale is stale, dt
    clock.t = t0 + 0.2
    d._handle(P.encode(P.Frame(SensorFrame(1, 0.04, (0, 0, 0), (0, 0, 0), (1.0, 0.0)))))
    clock.t = t0 + 0.2 + 0.099
    assert not d.stale  # a frame is news: the silence counts from it
    clock.t = t0 + 0.2 + 0.101
    assert d.stale


# ------------------------------------------------------------------ kinematics and hardware


def test_three_wheel_kinematics_by_hand():
    k = ThreeWheelKinematics((0.0, 2 * math.pi / 3, 4 * math.pi / 3), 0.2, 0.05)
    # pure rotation: every wheel rolls L * omega
    assert k.wheel_speeds(0.0, 0.0, 1.0) == pytest.approx((4.0, 4.0, 4.0))
    # sideways (+y) at 1 m/s: wheel at 0 deg rolls along +y fully, the others at cos(120) = -0.5
    assert k.wheel_speeds(0.0, 1.0, 0.0) == pytest.approx((20.0, -10.0, -10.0))
    # forward: -sin(theta) / r
    s3 = math.sqrt(3) / 2
    assert k.wheel_speeds(1.0, 0.0, 0.0) == pytest.approx((0.0, -s3 / 0.05, s3 / 0.05))


@pytest.mark.parametrize("v", [(1.0, 0.0, 0.0), (0.3, -1.2, 0.7), (-2.0, 0.5, -3.0)])
def test_kinematics_inverse_recovers_the_body_velocity(v):
    k = ThreeWheelKinematics()
    assert k.body_velocity(k.wheel_speeds(*v)) == pytest.approx(v)


def test_singular_wheel_layout_is_refused():
    with pytest.raises(ValueError, match="singular"):
        ThreeWheelKinematics((0.0, 0.0, math.pi / 2))


def test_hardware_backend_drives_wheels_and_stops_them():
    board = RecordingMotorBoard()
    hw = HardwareBackend(board, FixedLocalisation(pose=(0.0, 0.0, math.pi / 2), ball=(0.0, 2.0)))
    hw.read()
    hw.step(DriveCommand(4.0, 0.0))  # world +x, robot faces +y: body -y
    assert hw.v_set == pytest.approx((0.16, 0.0))
    expect = hw.kin.wheel_speeds(0.0, -0.16, 0.0)
    assert board.setpoints == pytest.approx(expect)
    r = hw.read()
    assert r.odometry == pytest.approx((0.16, 0.0, 0.0), abs=1e-12)
    hw.step(DriveCommand(30.0, 40.0))  # clipped to 4 m/s^2
    assert math.hypot(hw.v_set[0] - 0.16, hw.v_set[1]) == pytest.approx(0.16)
    hw.step(DriveCommand(0.0, 0.0, brake=True))
    assert board.setpoints == pytest.approx((0.0, 0.0, 0.0)) and hw.v_set == (0.0, 0.0)
    hw.step(None)  # the watchdog: board stop
    assert board.stops == 1
    for _ in range(200):
        hw.step(DriveCommand(4.0, 0.0))
    assert math.hypot(*hw.v_set) == pytest.approx(2.5)  # v_max
    assert max(abs(s) for s in board.setpoints) <= hw.wheel_speed_max + 1e-9


def test_hardware_backend_turns_to_face_with_the_reference_controller():
    from tribots.core.model import orientation_step

    board = RecordingMotorBoard()
    hw = HardwareBackend(board, FixedLocalisation(pose=(0.0, 0.0, 0.0), ball=(0.0, 2.0)))
    hw.read()
    hw.step(DriveCommand(0.0, 0.0, face=(0.0, 2.0)))
    _, w = orientation_step(0.0, 0.0, math.pi / 2, 0.04)
    assert hw.omega_set == pytest.approx(w) and w > 0
    assert board.setpoints == pytest.approx(hw.kin.wheel_speeds(0.0, 0.0, w))


# ------------------------------------------------------------------ recording


def _frame_wire(seq, ball=(2.0, 0.0), odo=(0.0, 0.0, 0.0)):
    return P.to_wire(P.Frame(SensorFrame(seq, seq * 0.04, (0.0, 0.0, 0.0), odo, ball), seq - 1))


def _cmd_wire(seq, cmd, frame_seq):
    return P.to_wire(P.Command(seq, cmd, frame_seq, 1.0))


def write_log(path, step, n=20, meta=None):
    with Recorder(path, meta or {"controller": "drivers.steps:DriveAtBall"}) as rec:
        for i in range(n):
            fw = _frame_wire(i, ball=(2.0 + 0.1 * i, 0.5), odo=(0.1 * i, 0.0, 0.0))
            rec.record("frame", fw)
            sensor = P.from_wire(fw).sensor
            rec.record("cmd", _cmd_wire(i + 1, step(sensor), i))
    return path


def test_log_round_trip_and_torn_tail(tmp_path):
    path = write_log(tmp_path / "a.log", DriveAtBall())
    log = read_log(path)
    assert log.header["meta"]["controller"] == "drivers.steps:DriveAtBall"
    assert len(log.records) == 40 and log.torn_bytes == 0
    whole = path.read_bytes()
    last = msgpack.packb({"k": "cmd", "t": 1.0, "m": _cmd_wire(99, DriveCommand(1, 2), 19)})
    for cut in (1, len(last) // 2, len(last) - 1):  # a crash mid-write of one more record
        path.write_bytes(whole + last[:cut])
        log = read_log(path)
        assert len(log.records) == 40 and log.torn_bytes == cut and "torn" in log.problem
    # reopening for appending cuts the torn tail first, so the stream stays readable
    with Recorder(path) as rec:
        rec.record("event", {"event": "stale"})
    log = read_log(path)
    assert len(log.records) == 41 and log.torn_bytes == 0
    assert log.records[-1]["m"] == {"event": "stale"}


def test_log_with_garbage_and_non_logs(tmp_path):
    path = write_log(tmp_path / "a.log", DriveAtBall(), n=3)
    with open(path, "ab") as f:
        f.write(b"\xc1\xc1\xc1garbage")
    log = read_log(path)
    assert len(log.records) == 6 and log.torn_bytes == 10
    other = tmp_path / "b.log"
    other.write_bytes(msgpack.packb({"k": "frame"}))
    with pytest.raises(LogError):
        read_log(other)
    (tmp_path / "c.log").write_bytes(b"")
    with pytest.raises(LogError):
        read_log(tmp_path / "c.log")


def test_replay_same_controller_matches_and_a_different_one_is_reported(tmp_path):
    path = write_log(tmp_path / "a.log", DriveAtBall())
    rep = replay(str(path), DriveAtBall())
    assert rep.frames == 20 and rep.compared == 20 and rep.differences == []
    rep = replay(str(path), Hold())
    assert rep.compared == 20 and len(rep.differences) == 20
    assert {d.frame_seq for d in rep.differences} == set(range(20))
    assert rep.differences[0].recorded == DriveAtBall()(
        P.from_wire(_frame_wire(0, (2.0, 0.5))).sensor
    )
    # a stateful controller: same class, fresh state, same commands
    path2 = write_log(tmp_path / "s.log", Smoothed())
    assert replay(str(path2), Smoothed()).differences == []
    assert replay(str(path2), DriveAtBall()).differences  # memory matters


def test_replay_skips_stale_brakes_and_reports_unanswered_frames(tmp_path):
    path = tmp_path / "a.log"
    step = DriveAtBall()
    with Recorder(path, {}) as rec:
        rec.record("frame", _frame_wire(0))
        rec.record("cmd", _cmd_wire(1, step(P.from_wire(_frame_wire(0)).sensor), 0))
        rec.record("cmd", _cmd_wire(2, DriveCommand.stop(), -1))  # stale: brake
        rec.record("frame_skipped", _frame_wire(1))
        rec.record("frame", _frame_wire(2))  # never answered
        rec.record("frame", _frame_wire(3))
        rec.record("cmd", _cmd_wire(3, step(P.from_wire(_frame_wire(3)).sensor), 3))
    rep = replay(str(path), DriveAtBall())
    assert rep.frames == 3 and rep.compared == 2 and rep.stale_commands == 1
    assert [(d.frame_seq, d.recorded) for d in rep.differences] == [(2, None)]


def test_command_delta():
    a = DriveCommand(1.0, 2.0, face=(1.0, 1.0))
    assert command_delta(a, a) == 0.0
    assert command_delta(a, DriveCommand(1.0, 2.5, face=(1.0, 1.0))) == 0.5
    assert command_delta(a, DriveCommand(1.0, 2.0)) == math.inf
    assert command_delta(DriveCommand(1, 1, True), DriveCommand(5, 5, True)) == 0.0
    assert command_delta(a, DriveCommand.stop()) == math.inf


# ------------------------------------------------------------------ the simulator backend


def test_sim_backend_reset_by_case_state_and_own_sequence():
    from sim.cases import make_cases
    from sim.presets import get_preset
    from tribots.evaluation.sim_server import SimBackend, state_row

    preset = get_preset("lattice")
    b = SimBackend(preset, seed=3)
    assert np.array_equal(b.ep.state, make_cases(preset, 10_000, 3)[0])
    b.reset(P.Reset(5, case=P.CaseRef(2006, 100, 42)))
    assert np.array_equal(b.ep.state, make_cases(preset, 100, 2006)[42])
    r = b.read(truth=True)
    assert r.episode == P.EpisodeInfo(1, 0, "running", 0.0, 5)
    s = make_cases(preset, 100, 2006)[42]
    assert r.truth.ball[2] == s[10] * s[8] and r.robot_pose[0] == s[0]
    b.reset(P.Reset(6))
    assert np.array_equal(b.ep.state, make_cases(preset, 10_000, 3)[1])
    row = state_row((0.0, 0.0, 4.0, 1.0, 0.0, 0.0), (2.0, 0.0, -3.0, 4.0))
    assert row[4] == pytest.approx(4.0 - 2 * math.pi) and row[10] == 5.0
    assert (row[8], row[9]) == (-0.6, 0.8)
    assert tuple(state_row((0,) * 6, (1, 1, 0, 0))[8:11]) == (1.0, 0.0, 0.0)


def test_sim_backend_brakes_when_the_motors_stop_and_freezes_after_the_outcome():
    from sim.presets import get_preset
    from tribots.evaluation.sim_server import SimBackend

    b = SimBackend(get_preset("grid"))
    b.reset(P.Reset(1, state=P.InitialState((0, 0, 0, 0.1, 0.0, 0), (1.2, 0.0, -0.2, 0.0))))
    b.step(None)
    assert b.ep.state[2] == pytest.approx(0.0, abs=1e-12)  # 0.1 m/s braked in one cycle
    for _ in range(200):
        b.step(DriveCommand(4.0, 0.0))
    r = b.read()
    assert r.episode.outcome in ("intercept", "contact", "timeout")
    cycle = r.episode.cycle
    b.step(DriveCommand(4.0, 0.0))
    assert b.read().episode.cycle == cycle  # the world stands still until a reset
    auto = SimBackend(get_preset("grid"), auto_reset=True)
    while auto.read().episode.outcome == "running":
        auto.step(DriveCommand(0.0, 0.0))
    auto.step(DriveCommand(0.0, 0.0))
    assert auto.read().episode.id == 1 and auto.read().episode.cycle == 0


def test_sim_backend_frame_time_lags_by_the_observation_delay():
    from sim.presets import get_preset
    from tribots.evaluation.sim_server import SimBackend

    b = SimBackend(get_preset("delay"))
    assert b.sim_info.command_delay_cycles == 3 and b.sim_info.observation_delay_cycles == 1
    for _ in range(3):
        b.step(DriveCommand(0.0, 0.0))
    r = b.read(truth=True)
    assert r.t == pytest.approx(0.08) and r.truth.t == pytest.approx(0.12)


# ------------------------------------------------------------------ controller steps


def test_drive_at_ball_is_the_naive_baselines_law():
    """One law for "drive at the ball": the frame step gives the naive kernel's numbers."""
    from tribots.core.state import BX, BY, RVX, RVY, RX, RY, STATE_SIZE
    from tribots.core.steering import naive_kernel

    rng = np.random.default_rng(1)
    step = DriveAtBall()
    for k in range(50):
        obs = np.zeros((1, STATE_SIZE))
        obs[0, [RX, RY, BX, BY]] = rng.uniform(-4.0, 4.0, 4)
        obs[0, [RVX, RVY]] = rng.uniform(-2.5, 2.5, 2)
        if k >= 40:  # near the desired velocity, where the law does not clip to A_MAX
            d = obs[0, [BX, BY]] - obs[0, [RX, RY]]
            obs[0, [RVX, RVY]] = 2.5 * d / np.hypot(*d) + rng.uniform(-0.02, 0.02, 2)
        out = np.zeros((1, 2))
        naive_kernel(obs, np.ones(1, dtype=bool), 2.5, out)
        row = obs[0]
        frame = SensorFrame(
            k, 0.04 * k, (row[RX], row[RY], 0.0), (row[RVX], row[RVY], 0.0), (row[BX], row[BY])
        )
        c = step(frame)
        assert (c.ax, c.ay) == (out[0, 0], out[0, 1]) and c.face == frame.ball and not c.brake
    assert step(SensorFrame(0, 0.0, None, (0.0, 0.0, 0.0), (1.0, 0.0))).brake  # lost itself
    assert step(SensorFrame(0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)).brake  # no ball
