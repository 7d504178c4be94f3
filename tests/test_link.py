"""The link over real sockets in one process: a bridge in a thread, the driver, raw peers.

Newest frame only after a flood, bad input from the robot side, a silent peer noticed and a
restarted one picked up again, the motor watchdog (their 100 ms limits are tested on a fake
clock in test_link_parts and test_protocol_limits; here only what load cannot change: never
before the limit), CurveZMQ refusing peers without an allowed key, ipc, invalid commands,
record and replay over the link, and lockstep giving exactly the in-process episode. All
endpoints are on loopback; every loop is bounded, and a bound is a guard, never a measure.
"""

import contextlib
import math
import tempfile
import threading
import time

import msgpack
import numpy as np
import pytest
import zmq
from link_support import step_loop, without_transport_heartbeats

from drivers import protocol as P
from drivers.client import Driver
from drivers.conformance.runner import run_conformance, summary
from drivers.record import Recorder, read_log
from drivers.replay import replay
from drivers.robot.backends import DummyBackend, clip_norm
from drivers.robot.bridge import Bridge
from drivers.security import configure, generate_keys, load_client_keys, load_server_keys
from drivers.steps import DriveAtBall, Hold
from tribots.core.types import DriveCommand, SensorFrame

T = 5.0  # generous timeout for anything that should take milliseconds


@contextlib.contextmanager
def serving(backend=None, mode="realtime", endpoint="tcp://127.0.0.1:*", curve=None):
    b = Bridge(backend or DummyBackend(), endpoint, mode=mode, curve=curve)
    bound = b.open()
    stop = threading.Event()
    th = threading.Thread(target=b.run, kwargs={"stop": stop, "max_seconds": 60}, daemon=True)
    th.start()
    try:
        yield b, bound
    finally:
        stop.set()
        th.join(T)
        b.close()


class FakeRobot:
    """A bare ROUTER standing in for the robot side, to send the driver anything at all."""

    def __init__(self) -> None:
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.ROUTER)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.SNDHWM, 100_000)
        self.sock.bind("tcp://127.0.0.1:*")
        self.endpoint = self.sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self.ident: bytes | None = None

    def accept(self, driver: Driver) -> None:
        end = time.monotonic() + T
        while not self.sock.poll(10) and time.monotonic() < end:
            driver.poll(0.0)  # the driver says hello from its poll until a peer answers
        ident, data = self.sock.recv_multipart(zmq.NOBLOCK)
        assert isinstance(P.decode(data), P.Hello)
        self.ident = ident
        self.send(P.encode(P.Welcome(1, "fake", "robot", "realtime")))

    def send(self, data: bytes | list[bytes]) -> None:
        parts = data if isinstance(data, list) else [data]
        self.sock.send_multipart([self.ident, *parts])

    def frame(self, seq: int, **over) -> bytes:
        d = P.to_wire(P.Frame(SensorFrame(seq, seq * 0.04, (0, 0, 0), (0, 0, 0), (1.0, 0.0))))
        d.update(over)
        return msgpack.packb(d)

    def close(self) -> None:
        self.sock.close(0)
        self.ctx.term()


@pytest.fixture
def fake():
    f = FakeRobot()
    yield f
    f.close()


def connected_driver(endpoint: str, **kw) -> tuple[Driver, P.Frame]:
    """A driver with a session, and the first frame (sent right after the welcome)."""
    d = Driver(endpoint, **kw).open()
    f = d.wait_frame(T)
    assert d.connected and f is not None, "no welcome and frame"
    return d, f


def drive(d: Driver, step, f: P.Frame, n: int) -> P.Frame:
    """Answer ``n`` frames (lockstep: each command brings the next frame)."""
    for _ in range(n):
        seq = d.send(step(f.sensor), f.sensor.seq)
        f = d.wait_frame(T, lambda f, s=seq: f.cmd_seq == s)
        assert f is not None
    return f


# ------------------------------------------------------------------ controller side


def _drain_until_pong(fake: FakeRobot, d: Driver, seq: int) -> None:
    """Let the driver take everything off its socket without handing a frame out, until it
    answers the ping ``seq`` the robot side sent last: one connection keeps its order, so by
    then every message sent before the ping has been received."""
    end = time.monotonic() + T  # a guard only
    while time.monotonic() < end:
        d._drain()
        while fake.sock.poll(0):
            _, data = fake.sock.recv_multipart()
            m = P.decode(data)
            if isinstance(m, P.Pong) and m.seq == seq:
                return
        fake.sock.poll(1)
    raise AssertionError(f"no pong {seq}")


def test_driver_hands_out_only_the_newest_frame_after_a_flood(fake, monkeypatch):
    """After a flood of ``n`` frames the controller did not read, the next read gives the
    newest and the ``n - 1`` older are skipped and counted; none of this depends on timing
    (the ping after the flood says when all of it has arrived)."""
    without_transport_heartbeats(monkeypatch)
    d = Driver(fake.endpoint).open()
    try:
        fake.accept(d)
        n = 3000
        for seq in range(1, n + 1):
            fake.send(fake.frame(seq))
        fake.send(P.encode(P.Ping(77, 0.0)))
        _drain_until_pong(fake, d, 77)
        f = d.poll(0.0)
        assert f is not None and f.sensor.seq == n
        assert d.poll(0.0) is None  # no backlog left behind
        s = d.stats()
        assert (s["frames"], s["superseded"]) == (1, n - 1)
        # read while the flood is arriving: whatever the timing, frames come out newer each
        # time, the newest last, and every frame is handed out or counted as skipped, once
        for seq in range(n + 1, 2 * n + 1):
            fake.send(fake.frame(seq))
        got = []
        end = time.monotonic() + T  # a guard only
        while (not got or got[-1] < 2 * n) and time.monotonic() < end:
            f = d.poll(0.02)
            if f is not None:
                got.append(f.sensor.seq)
        assert got and got[-1] == 2 * n and got == sorted(set(got))
        s = d.stats()
        assert s["frames"] == 1 + len(got) and s["frames"] + s["superseded"] == 2 * n
    finally:
        d.close()


def test_driver_drops_and_counts_bad_messages_from_the_robot_side(fake, caplog):
    d = Driver(fake.endpoint).open()
    try:
        fake.accept(d)
        good = fake.frame(1)
        bad = [
            b"\x00garbage\xc1",
            b"",
            good[:-3],
            good + b"\x01",
            fake.frame(2, pad=[0] * 5000),  # oversized
            fake.frame(3, robot_pose=[math.nan, 0.0, 0.0]),
            fake.frame(4, odometry=[math.inf, 0.0, 0.0]),
            fake.frame(5, odometry="fast"),
            fake.frame(6, motors_stopped=1),
            fake.frame(7, v=0),  # an old protocol version
            msgpack.packb({"type": "cmd", "v": 1}),  # wrong direction
            msgpack.packb({"type": "what", "v": 1}),
            [good, b"second part"],
        ]
        with caplog.at_level("WARNING", logger="drivers.client"):
            for m in bad:
                fake.send(m)
            fake.send(fake.frame(10))
            fake.send(fake.frame(9))  # older than the last one: out of order
            f = d.wait_frame(T)
            end = time.monotonic() + T  # a guard: frame 9 comes after 10, whenever it comes
            while d.drops.by_reason["order"] == 0 and time.monotonic() < end:
                d.poll(0.01)
        assert f is not None and f.sensor.seq == 10
        assert d.drops.total == len(bad) + 1
        assert d.drops.by_reason["order"] == 1 and d.drops.by_reason["range"] == 2
        assert d.drops.by_reason["version"] == 1 and d.drops.by_reason["multipart"] == 1
        assert any(
            "controller: dropped a bad message from robot side" in r.getMessage()
            and "'robot_pose'[0] is nan" in r.getMessage()
            for r in caplog.records
        )
        fake.send(fake.frame(11))
        assert d.wait_frame(T).sensor.seq == 11  # still fine
    finally:
        d.close()


def test_a_silent_peer_makes_the_link_stale_and_a_restarted_one_is_picked_up():
    calls = []

    def step(frame):
        calls.append(frame.seq)
        return DriveCommand(0.0, 0.0)

    d = None
    try:
        with serving() as (first, endpoint):
            first.frame_seq = 10_000  # the new bridge below starts at 0: far below, whatever
            d, _ = connected_driver(endpoint)  # the timing
            link, loop = step_loop(d, step)
            end = time.monotonic() + T
            while len(calls) < 5 and time.monotonic() < end:
                loop.cycle()
                time.sleep(0.002)
            assert len(calls) >= 5  # the step runs only on a fresh link
        # leaving the block closed the bridge: the robot side is silent from now on
        t_last = d._last_rx
        n_calls = len(calls)
        end = time.monotonic() + T
        while not d.stale and time.monotonic() < end:
            d.poll(0.002)
        noticed = time.monotonic() - t_last
        assert d.stale
        # never before the limit; the limit itself is tested on a fake clock
        # (test_link_parts: test_the_link_is_stale_after_100ms_of_silence_and_not_before)
        assert noticed > d.link_timeout, f"noticed after {noticed * 1000:.0f} ms"
        n_sent, stale0, brakes0 = len(link.sent), loop.stats.stale_cycles, loop.stats.brakes
        assert not loop.cycle()  # stale: the behaviours do not run, a brake goes out instead
        assert [(c, fs) for c, fs, _ in link.sent[n_sent:]] == [(DriveCommand.stop(), -1)]
        assert len(calls) == n_calls
        assert (loop.stats.stale_cycles, loop.stats.brakes) == (stale0 + 1, brakes0 + 1)
        with serving(endpoint=endpoint):  # the same endpoint again, a fresh bridge
            end = time.monotonic() + T
            while len(calls) < n_calls + 3 and time.monotonic() < end:
                loop.cycle()
                time.sleep(0.002)
            assert len(calls) >= n_calls + 3
            assert calls[n_calls - 1] >= 10_000 > calls[-1]  # the new bridge numbers anew
            assert d.counts["welcome"] >= 2 and d.counts["stale"] >= 1
    finally:
        if d is not None:
            d.close()


def test_an_invalid_command_from_the_controller_becomes_a_brake(caplog):
    backend = DummyBackend()
    with serving(backend, mode="lockstep") as (_, endpoint):
        d, f = connected_driver(endpoint)
        try:
            with caplog.at_level("ERROR", logger="drivers.client"):
                seq = d.send(DriveCommand(math.nan, 1.0), f.sensor.seq)
                f2 = d.wait_frame(T, lambda f: f.cmd_seq == seq)
            assert f2 is not None and d.counts["invalid_command"] == 1
            assert backend.commands[-1] == DriveCommand.stop()
            assert "invalid command" in caplog.text
        finally:
            d.close()


# ------------------------------------------------------------------ robot side


def test_watchdog_stops_the_motors_after_a_silence_and_reports_it():
    backend = DummyBackend()
    with serving(backend) as (bridge, endpoint):
        d, _ = connected_driver(endpoint)
        try:
            link, loop = step_loop(d, DriveAtBall())
            end = time.monotonic() + T
            while (bridge.counts["cmd"] < 5 or d.motors_stopped) and time.monotonic() < end:
                loop.cycle()
                time.sleep(0.002)
            assert not d.motors_stopped
            # a loaded machine may have tripped the watchdog already: count from here
            trips, stops = bridge.watchdog.trips, backend.stops
            t_cmd = time.monotonic()
            last = d.send(DriveCommand(1.0, 0.0))

            def stopped_after_last() -> bool:
                st = d.last_status
                return st is not None and st.motors_stopped and st.cmd_seq == last

            end = time.monotonic() + T
            while not stopped_after_last() and time.monotonic() < end:
                d.poll(0.002)
            t_status = time.monotonic()
            assert stopped_after_last() and d.last_status.reason == "watchdog"
            # never before the limit; the limit itself is tested on handed-in times
            # (test_protocol_limits: test_the_motors_stop_100ms_after_the_last_command_...)
            assert t_status - t_cmd >= bridge.watchdog.timeout
            assert (backend.stops, bridge.watchdog.trips) == (stops + 1, trips + 1)
            f = d.wait_frame(T)
            assert f.sensor.motors_stopped and backend.commands[-1] is None  # braking
            n_sent = len(link.sent)
            end = time.monotonic() + T
            while not loop.cycle() and time.monotonic() < end:  # until a frame is answered
                time.sleep(0.002)
            cmd, frame_seq, seq = link.sent[-1]
            assert len(link.sent) == n_sent + 1 and frame_seq >= 0 and seq is not None
            f = d.wait_frame(T, lambda f: f.cmd_seq == seq)
            assert not f.sensor.motors_stopped and d.last_status.reason == "command"
        finally:
            d.close()


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_bridge_passes_the_conformance_kit(mode):
    with serving(mode=mode) as (bridge, endpoint):
        checks = run_conformance(endpoint)
        s = summary(checks)
        assert s["passed"], [c.as_dict() for c in checks if c.passed is False]
        assert s["n_pass"] >= 18
        assert bridge.drops.total >= 19


def test_curve_lets_through_only_an_allowed_key(tmp_path):
    generate_keys(tmp_path)
    server, client = load_server_keys(tmp_path), load_client_keys(tmp_path)
    with serving(curve=server) as (bridge, endpoint):
        d, _ = connected_driver(endpoint, curve=client)
        try:
            assert d.wait_frame(T) is not None
            hellos, drops, own = bridge.counts["hello"], bridge.drops.total, d.counts["hello"]
            ctx = zmq.Context()
            strangers = []
            stranger_pub, stranger_sec = zmq.curve_keypair()
            other_pub, _ = zmq.curve_keypair()
            for kind in ("plain", "unknown key", "wrong server key"):
                s = ctx.socket(zmq.DEALER)
                configure(s)
                if kind == "unknown key":
                    s.curve_publickey, s.curve_secretkey = stranger_pub, stranger_sec
                    s.curve_serverkey = server.public
                elif kind == "wrong server key":
                    s.curve_publickey, s.curve_secretkey = client.public, client.secret
                    s.curve_serverkey = other_pub
                s.connect(endpoint)
                strangers.append((kind, s))
            hello = P.encode(P.Hello(name="intruder"))
            cmd = P.encode(P.Command(10**6, DriveCommand(4.0, 0.0)))
            end = time.monotonic() + 0.8
            got = {kind: 0 for kind, _ in strangers}
            while time.monotonic() < end:
                for kind, s in strangers:
                    for data in (hello, cmd, b"garbage"):
                        with contextlib.suppress(zmq.Again):
                            s.send(data, zmq.NOBLOCK)
                    while s.poll(0):
                        s.recv_multipart()
                        got[kind] += 1
                d.poll(0.02)
            for _, s in strangers:
                s.close(0)
            ctx.term()
            assert got == {"plain": 0, "unknown key": 0, "wrong server key": 0}
            # nothing of theirs reached the bridge: no hello, no drop, no command
            # (the real driver may say hello again if this busy loop made it late)
            assert bridge.counts["hello"] - hellos <= d.counts["hello"] - own
            assert bridge.drops.total == drops and bridge.peer_name == "tribots"
            assert 10**6 not in {d.last_frame.cmd_seq}
            assert d.wait_frame(T) is not None and not d.stale  # the real controller goes on
        finally:
            d.close()


def test_ipc_transport_in_lockstep():
    with tempfile.TemporaryDirectory(prefix="tbl") as tmp:
        with serving(mode="lockstep", endpoint=f"ipc://{tmp}/link.sock") as (_, endpoint):
            d, f = connected_driver(endpoint)
            try:
                f = drive(d, DriveAtBall(), f, 20)
                assert f.cmd_seq == d._cmd_seq and f.sensor.seq == 20
            finally:
                d.close()


# ------------------------------------------------------------------ record, replay, lockstep


def _run_episode(d: Driver, step, reset: P.Reset | None = None, case=None) -> list[P.Frame]:
    """Reset a simulator to ``case`` and run ``step`` over the link until the episode ends."""
    rseq = d.reset(case=case)
    f = d.wait_frame(T, lambda f: f.episode.reset_seq == rseq)
    frames = [f]
    end = time.monotonic() + 30
    while f.episode.outcome == "running" and time.monotonic() < end:
        seq = d.send(step(f.sensor), f.sensor.seq)
        f = d.wait_frame(T, lambda f, s=seq: f.cmd_seq == s)
        frames.append(f)
    return frames


def test_a_frame_waiting_when_a_welcome_arrives_is_still_in_the_log(fake, tmp_path):
    """Nothing the link delivered may be missing from a log (issue 12, defect 6): a frame
    still waiting in the driver when a new welcome arrives (a reconnection) is recorded as
    skipped and counted, not silently forgotten."""
    path = tmp_path / "run.log"
    rec = Recorder(path, {"controller": "test"})
    d = Driver(fake.endpoint, recorder=rec).open()
    try:
        fake.accept(d)
        assert d.wait_frame(0.05) is None  # the welcome is in; no frame yet
        fake.send(fake.frame(1))
        fake.send(P.encode(P.Welcome(1, "fake", "robot", "realtime")))  # a new session
        # receive both without handing the frame out (poll would hand it out at once if it
        # came alone): the frame is waiting when the welcome arrives
        end = time.monotonic() + T
        while d.counts["welcome"] < 2 and time.monotonic() < end:
            d.sock.poll(10)
            d._drain()
        assert d.counts["welcome"] == 2
        fake.send(fake.frame(1))  # the new session's first frame (seq starts again)
        got = d.wait_frame(T)
        assert got is not None and got.sensor.seq == 1
        stats = d.stats()
    finally:
        d.close()
        rec.close()
    log = read_log(path)
    frames = [(r["k"], r["m"]["seq"]) for r in log.records if r["k"].startswith("frame")]
    assert frames == [("frame_skipped", 1), ("frame", 1)]
    assert stats["frames"] == 1 and stats["superseded"] == 1


def test_a_frame_waiting_when_the_driver_closes_is_still_in_the_log(fake, tmp_path):
    """A frame received but not yet handed out when the run ends is recorded as skipped."""
    path = tmp_path / "run.log"
    d = Driver(fake.endpoint, recorder=Recorder(path, {"controller": "test"})).open()
    try:
        fake.accept(d)
        assert d.wait_frame(0.05) is None
        fake.send(fake.frame(1))
        end = time.monotonic() + T
        while d._pending is None and time.monotonic() < end:  # received, not handed out
            d.sock.poll(10)
            d._drain()
    finally:
        d.close()
    kinds = [(r["k"], r["m"].get("seq")) for r in read_log(path).records]
    assert ("frame_skipped", 1) in kinds and d.stats()["superseded"] == 1


def test_what_came_before_the_recorder_is_in_the_log_in_order(fake, tmp_path):
    """A run attaches its recorder once the welcome has named the robot side, and frames may
    have come and been superseded by then: the driver keeps them and the log starts with the
    welcome, the skipped frames and the frame handed out, in the order they came."""
    path = tmp_path / "run.log"
    d = Driver(fake.endpoint, keep_for_recorder=True).open()
    try:
        fake.accept(d)
        for k in (1, 2, 3):
            fake.send(fake.frame(k))
        end = time.monotonic() + T
        got = None
        while got is None and time.monotonic() < end:  # 1 and 2 superseded unless read in time
            got = d.poll(0.01)
        while got is not None and got.sensor.seq < 3 and time.monotonic() < end:
            got = d.poll(0.01) or got
        d.attach_recorder(Recorder(path, {"controller": "test"}))
        fake.send(fake.frame(4))
        assert d.wait_frame(T) is not None
    finally:
        d.close()
    records = [(r["k"], r["m"].get("seq")) for r in read_log(path).records]
    assert records[0][0] == "welcome"
    frames = [(k, seq) for k, seq in records if k in ("frame", "frame_skipped")]
    assert [seq for _, seq in frames] == [1, 2, 3, 4]  # every frame, once, in order
    st = d.stats()
    assert len(frames) == st["frames"] + st["superseded"]


def test_at_most_early_records_max_are_kept_for_a_recorder_and_the_rest_counted(tmp_path):
    """The keep limit: exactly EARLY_RECORDS_MAX messages before the recorder are all logged;
    one more is dropped, counted, and the log says how many."""
    from drivers.client import EARLY_RECORDS_MAX

    for extra, dropped in ((0, 0), (1, 1)):
        d = Driver("tcp://127.0.0.1:5555", keep_for_recorder=True)
        for k in range(EARLY_RECORDS_MAX + extra):
            d._record("frame", {"seq": k})
        path = tmp_path / f"run{extra}.log"
        with Recorder(path, {"controller": "test"}) as rec:
            d.attach_recorder(rec)
        records = read_log(path).records
        assert sum(r["k"] == "frame" for r in records) == EARLY_RECORDS_MAX
        assert d.counts["early_dropped"] == dropped
        events = [r["m"] for r in records if r["k"] == "event"]
        assert events == ([{"event": "early_dropped", "n": 1}] if dropped else [])


def test_without_keep_for_recorder_nothing_is_kept(fake):
    d = Driver(fake.endpoint).open()
    try:
        fake.accept(d)
        fake.send(fake.frame(1))
        assert d.wait_frame(T) is not None
        assert d._early is None
    finally:
        d.close()


def test_replay_compares_nothing_for_a_frame_the_loop_braked_on(tmp_path):
    """The first frame of a run can reach a loop whose link is stale by then: the loop brakes
    (frame_seq -1) instead of acting on it; that is no difference of the controller."""
    path = tmp_path / "run.log"
    frames = [SensorFrame(k, 0.04 * k, (0, 0, 0), (0, 0, 0), (2.0, 1.0)) for k in (0, 1)]
    sent = [(DriveCommand.stop(), -1), (DriveAtBall()(frames[1]), 1)]
    with Recorder(path, {"controller": "drivers.steps:DriveAtBall"}) as rec:
        for k, (f, (cmd, answers)) in enumerate(zip(frames, sent, strict=True)):
            rec.record("frame", P.to_wire(P.Frame(f)))
            rec.record("cmd", P.to_wire(P.Command(k + 1, cmd, answers, 0.0)))
    rep = replay(str(path), DriveAtBall())
    assert rep.frames == 2 and rep.stale_commands == 1 and rep.compared == 1
    assert rep.differences == []


def test_record_over_the_link_and_replay(tmp_path):
    from sim.presets import get_preset
    from tribots.evaluation.sim_server import SimBackend

    path = tmp_path / "run.log"
    rec = Recorder(path, {"controller": "drivers.steps:DriveAtBall"})
    with serving(SimBackend(get_preset("lattice")), mode="lockstep") as (_, endpoint):
        d, _ = connected_driver(endpoint, recorder=rec)
        try:
            frames = _run_episode(d, DriveAtBall(), case=P.CaseRef(2006, 10, 4))
        finally:
            d.close()
    log = read_log(path)
    kinds = [r["k"] for r in log.records]
    assert kinds.count("cmd") == len(frames) - 1 and "welcome" in kinds and "reset" in kinds
    rep = replay(str(path), DriveAtBall())
    # the first frame, answered by the reset rather than a command, is not compared
    assert rep.frames == len(frames) + 1 and rep.compared == len(frames) - 1
    assert rep.differences == []
    rep = replay(str(path), Hold())
    assert len(rep.differences) == rep.compared > 0


def test_lockstep_link_gives_exactly_the_in_process_episode():
    """Over the link, with the delay preset, the same controller gets the same episode."""
    from sim.batch import Episode
    from sim.cases import make_cases
    from sim.presets import get_preset
    from sim.sensors import SensorModel
    from tribots.evaluation.sim_server import SimBackend

    preset = get_preset("delay")
    with serving(SimBackend(preset), mode="lockstep") as (_, endpoint):
        d, _ = connected_driver(endpoint, truth=True)
        try:
            frames = _run_episode(d, DriveAtBall(), case=P.CaseRef(2006, 20, 3))
        finally:
            d.close()
    ep = Episode(preset, make_cases(preset, 20, 2006)[3])
    sensors, step, local = SensorModel(), DriveAtBall(), []
    while True:
        seen = max(0, ep.cycle - preset.observation_delay_cycles) * 0.04
        local.append((sensors.frame(ep.observe(), seen), ep.state))
        if ep.done:
            break
        c = step(local[-1][0])
        ep.step(*clip_norm(c.ax, c.ay, 4.0))
    assert len(frames) == len(local)
    for f, (sf, state) in zip(frames, local, strict=True):
        assert f.sensor.robot_pose == sf.robot_pose and f.sensor.ball == sf.ball
        assert f.sensor.t == sf.t
        assert np.array_equal(np.array(f.truth.robot), state[[0, 1, 4, 2, 3, 5]])
    assert frames[-1].episode.outcome == ep.outcome and frames[-1].episode.time == ep.time


def test_conformance_without_a_peer_fails_the_handshake_and_runs_nothing_else():
    checks = run_conformance("tcp://127.0.0.1:1", timeout=0.2)
    assert [(c.name, c.passed) for c in checks] == [
        ("handshake", False),
        ("(remaining checks)", False),
    ]
    assert "no valid welcome within 0.2 s" in checks[0].detail
