"""The link's limits at their boundaries (issue 12: mutations of these lines passed the whole
suite): names are limited in bytes, not characters; a message of exactly the size limit is
taken; and a command whose seq repeats or goes back is dropped as ``order``, applies nothing
and does not feed the watchdog."""

import time

import msgpack
import pytest
import zmq
from link_support import without_transport_heartbeats

from drivers import protocol as P
from drivers.conformance.client import RawLink
from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import Bridge
from tribots.core.types import DriveCommand

T = 5.0  # only a guard: every answer here takes milliseconds


def hello_bytes(**fields) -> bytes:
    return msgpack.packb({**P.to_wire(P.Hello()), **fields})


def test_a_name_is_limited_in_bytes_not_characters() -> None:
    assert P.MAX_NAME == 64
    ok = "é" * 32  # 64 bytes
    assert P.decode(hello_bytes(name=ok), accept=P.ROBOT_ACCEPTS).name == ok
    for name in ("é" * 33, "é" * 40, "x" * 65):  # 66, 80 and 65 bytes (33, 40, 65 characters)
        with pytest.raises(P.BadMessage) as info:
            P.decode(hello_bytes(name=name), accept=P.ROBOT_ACCEPTS)
        assert info.value.reason == "range" and "64 bytes" in str(info.value)


def padded_to(n: int) -> bytes:
    """A valid hello of exactly ``n`` bytes (unknown keys are ignored by design)."""
    d = P.to_wire(P.Hello())
    for i in range(15):
        d[f"pad{i:02d}"] = "x" * 250
    d["pad99"] = ""
    d["pad99"] = "x" * (n - len(msgpack.packb(d)) - 1)  # a str of 32-255 has a 2-byte header
    data = msgpack.packb(d)
    assert len(data) == n, len(data)
    return data


def test_a_message_of_exactly_the_size_limit_is_taken_and_one_byte_more_is_not() -> None:
    assert P.MAX_MESSAGE_BYTES == 4096
    assert isinstance(P.decode(padded_to(4096), accept=P.ROBOT_ACCEPTS), P.Hello)
    with pytest.raises(P.BadMessage) as info:
        P.decode(padded_to(4097), accept=P.ROBOT_ACCEPTS)
    assert info.value.reason == "size"


@pytest.fixture
def lockstep_bridge():
    yield from _lockstep_bridge()


@pytest.fixture
def flood_bridge(monkeypatch: pytest.MonkeyPatch):
    """A lockstep bridge whose sockets, and the raw links made after it, have no transport
    heartbeat (see ``link_support.without_transport_heartbeats``)."""
    without_transport_heartbeats(monkeypatch)
    yield from _lockstep_bridge()


def _lockstep_bridge():
    b = Bridge(DummyBackend(), "tcp://127.0.0.1:*", mode="lockstep")
    endpoint = b.open()
    ctx = zmq.Context()
    link = RawLink(ctx, endpoint, None)
    try:
        yield b, link
    finally:
        link.close()
        ctx.term()
        b.close()


def serve_until(b: Bridge, link: RawLink, done) -> None:
    end = time.monotonic() + T
    while time.monotonic() < end:
        b.run(max_seconds=0.01)
        link.pump(0.0)
        if done():
            return
    raise AssertionError("the bridge did not answer in time")


@pytest.mark.parametrize("second", [5, 4])
def test_a_repeated_or_older_command_seq_is_dropped_as_order_and_feeds_nothing(
    lockstep_bridge, second: int
) -> None:
    b, link = lockstep_bridge
    link.hello()
    serve_until(b, link, lambda: link.last_frame is not None)
    first = DriveCommand(1.0, 0.0)
    link.send(P.Command(5, first, link.last_frame.sensor.seq, time.monotonic()))
    serve_until(b, link, lambda: b.cmd is not None and b.cmd.seq == 5)
    fed = b.watchdog.last_feed
    frames = b.counts["frame"]
    link.send(P.Command(second, DriveCommand(-1.0, 0.0), link.last_frame.sensor.seq, 0.0))
    serve_until(b, link, lambda: b.drops.total == 1)
    assert b.drops.by_reason["order"] == 1
    assert b.cmd.seq == 5 and b.held == first  # the motors carry on with the first
    assert b.watchdog.last_feed == fed  # a repeat does not keep the motors alive
    assert b.counts["frame"] == frames  # and does not step a lockstep simulator


def test_strangers_are_dropped_unread_beyond_a_small_budget() -> None:
    """Issue 12, defect 9: a flood from a stranger cost the session its frame rate. Only the
    controller in session is always decoded; a stranger gets a few small messages per drain
    (enough to say hello or take over), the rest is dropped before decoding."""
    from drivers.robot.bridge import STRANGER_BUDGET, STRANGER_MAX_BYTES

    b = Bridge(DummyBackend(), "tcp://127.0.0.1:*")
    b.peer = b"controller"
    small, big = b"x" * 100, b"x" * (STRANGER_MAX_BYTES + 1)
    b._stranger_budget = STRANGER_BUDGET
    assert [b._admit(b"stranger", [b"stranger", small]) for _ in range(STRANGER_BUDGET + 2)] == (
        [True] * STRANGER_BUDGET + [False, False]
    )
    assert all(b._admit(b"controller", [b"controller", big]) for _ in range(100))
    b._stranger_budget = STRANGER_BUDGET
    assert not b._admit(b"stranger", [b"stranger", big])
    assert b._admit(b"stranger", [b"stranger", b"x" * STRANGER_MAX_BYTES])
    assert not b._admit(b"stranger", [b"stranger", small, small])  # multipart: not a hello


def test_a_strangers_large_messages_are_never_decoded_and_the_session_goes_on(
    lockstep_bridge, monkeypatch: pytest.MonkeyPatch
) -> None:
    from drivers.robot.bridge import STRANGER_MAX_BYTES

    b, link = lockstep_bridge
    link.hello()
    serve_until(b, link, lambda: link.last_frame is not None)
    decoded: list[int] = []
    real = P.decode

    def counting(data, *a, **k):
        decoded.append(len(data))
        return real(data, *a, **k)

    monkeypatch.setattr(P, "decode", counting)
    ctx = zmq.Context()
    stranger = RawLink(ctx, b.bound, None)
    try:
        junk = b"\x81" + b"x" * STRANGER_MAX_BYTES  # larger than any hello
        sent = sum(stranger.raw(junk) for _ in range(300))
        serve_until(b, link, lambda: b.drops.by_reason["peer"] >= sent > 0)
        assert not [n for n in decoded if n > STRANGER_MAX_BYTES]
        seq = link.command(DriveCommand(0.5, 0.0))  # the session's controller still commands
        serve_until(b, link, lambda: b.cmd is not None and b.cmd.seq == seq)
    finally:
        stranger.close()
        ctx.term()


def test_a_command_counts_from_its_arrival_not_from_when_it_is_handled(lockstep_bridge) -> None:
    """Issue 12, defect 8: the watchdog is fed with the time a command was taken off the
    socket, so a backlog handled later does not keep the motors alive longer."""
    b, link = lockstep_bridge
    link.hello()
    serve_until(b, link, lambda: link.last_frame is not None)
    data = P.encode(P.Command(7, DriveCommand(1.0, 0.0), link.last_frame.sensor.seq, 0.0))
    b._handle(b.peer, data, 1234.5)  # as if it had arrived at 1234.5 and is handled now
    assert b.cmd.seq == 7 and b.watchdog.last_feed == 1234.5


def test_the_motors_stop_100ms_after_the_last_command_and_not_before(lockstep_bridge) -> None:
    """The bridge's watchdog at its boundary, on times handed in (the command's arrival stamp,
    the moment the bridge looks): running at 99 ms, stopped and reported at 101 ms; a limit
    20% off either way fails this."""
    b, link = lockstep_bridge
    link.hello()
    serve_until(b, link, lambda: link.last_frame is not None)
    t0 = 1000.0
    data = P.encode(P.Command(1, DriveCommand(1.0, 0.0), link.last_frame.sensor.seq, 0.0))
    b._handle(b.peer, data, t0)
    assert not b.watchdog.stopped
    b._check_watchdog(t0 + 0.099)
    assert not b.watchdog.stopped and b.backend.stops == 0
    b._check_watchdog(t0 + 0.101)
    assert b.watchdog.stopped and b.watchdog.trips == 1 and b.backend.stops == 1
    b._check_watchdog(t0 + 0.5)
    assert b.watchdog.trips == 1  # once per silence
    said = lambda: [m for _, m in link.log if isinstance(m, P.Status)]  # noqa: E731
    serve_until(b, link, lambda: len(said()) == 2)
    assert [(m.motors_stopped, m.reason) for m in said()] == [
        (False, "command"),
        (True, "watchdog"),
    ]


def test_the_motor_boards_get_their_own_timeout_when_they_have_one() -> None:
    from drivers.robot.hardware import (
        BOARD_TIMEOUT_S,
        FixedLocalisation,
        HardwareBackend,
        RecordingMotorBoard,
    )

    assert P.WATCHDOG_S < BOARD_TIMEOUT_S <= 0.15
    board = RecordingMotorBoard()
    HardwareBackend(board, FixedLocalisation())
    assert board.timeout == BOARD_TIMEOUT_S
    board = RecordingMotorBoard()
    HardwareBackend(board, FixedLocalisation(), board_timeout=None)
    assert board.timeout is None

    class Plain:  # a board without the optional method still works
        def set_wheel_speeds(self, speeds):
            pass

        def wheel_speeds(self):
            return (0.0, 0.0, 0.0)

        def stop(self):
            pass

    HardwareBackend(Plain(), FixedLocalisation())
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="board_timeout"):
            HardwareBackend(RecordingMotorBoard(), FixedLocalisation(), board_timeout=bad)


def test_a_strangers_flood_is_dropped_and_counted_and_the_session_loses_nothing(
    flood_bridge, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 12, defect 9, by counts (no timing): a stranger floods small commands while the
    controller in session commands. Every stranger message is dropped and counted, at most
    ``STRANGER_BUDGET`` per drain decoded; every one of the session's commands reaches the
    motors, in order, none of the stranger's does; on the bridge's clock (a fake one,
    40 ms a command) the watchdog never trips while the controller keeps sending."""
    import types

    import drivers.robot.bridge as bridge_module
    from drivers.robot.bridge import STRANGER_BUDGET

    b, link = flood_bridge
    link.hello()
    serve_until(b, link, lambda: link.last_frame is not None)
    now = [b.t0 + 1000.0]  # the bridge's times (status stamps) count from its t0
    monkeypatch.setattr(bridge_module, "time", types.SimpleNamespace(monotonic=lambda: now[0]))
    decoded, drains = [0], [0]
    real_decode, real_drain = P.decode, b._drain

    def counting_decode(data, *a, **k):
        decoded[0] += k.get("accept") is P.ROBOT_ACCEPTS  # received, not checked on the way out
        return real_decode(data, *a, **k)

    def counting_drain() -> None:
        drains[0] += 1
        real_drain()

    monkeypatch.setattr(P, "decode", counting_decode)
    monkeypatch.setattr(b, "_drain", counting_drain)

    def pump(done) -> None:
        end = time.monotonic() + T  # a guard only
        while not done() and time.monotonic() < end:
            if b.sock.poll(1):
                b._drain()
            b._check_watchdog(now[0])
            link.pump(0.0)
        assert done()

    ctx = zmq.Context()
    stranger = RawLink(ctx, b.bound, None)
    stranger.seq = 10**6
    try:
        flood = P.encode(P.Command(10**6, DriveCommand(4.0, 0.0), 0, 0.0))
        sent, mine = 0, []
        for k in range(40):
            sent += sum(stranger.raw(flood) for _ in range(300))
            now[0] += 0.04  # the controller's next cycle
            mine.append(DriveCommand(0.01 * (k + 1), 0.0))
            seq = link.command(mine[-1])
            pump(lambda s=seq: b.cmd is not None and b.cmd.seq == s)
            assert b.watchdog.last_feed == now[0]  # fed at this command's arrival
        pump(lambda: b.drops.by_reason["peer"] >= sent)
        stranger.pump(0.0)
    finally:
        stranger.close()
        ctx.term()
    assert sent >= 40 * 16  # the flood left the stranger (a full queue refuses the rest)
    assert b.drops.by_reason["peer"] == sent and b.drops.total == sent
    assert decoded[0] - len(mine) <= STRANGER_BUDGET * drains[0]  # the rest unread
    assert b.backend.commands == mine  # each of the session's commands, nothing else
    assert b.counts["cmd"] == len(mine) and b.watchdog.trips == 0 and not b.watchdog.stopped
    now[0] += 0.101  # the clock is live: silence from the controller does trip it
    b._check_watchdog(now[0])
    assert b.watchdog.trips == 1
