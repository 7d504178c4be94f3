"""The serial motor board against a fake board on a pseudo-terminal pair: the real pyserial code
path (``serial.Serial`` on the pty's slave device) and the line protocol of
``drivers/robot/boardline.py``.

No test depends on a real-time window: the board's own timeout runs on a fake clock, and the
reads that must time out (a silent board) only have a generous upper bound as a hang guard."""

import math
import os
import time

import pytest

pytest.importorskip("serial")

from drivers.robot.boardline import (  # noqa: E402
    MAX_LINE,
    SPEED_RESOLUTION,
    LineError,
    checksum,
    frame,
    unframe,
)
from drivers.robot.fakeboard import FakeBoard, PtyBoard  # noqa: E402
from drivers.robot.serialboard import (  # noqa: E402
    SILENT_AFTER,
    SILENT_PROBE_S,
    MotorBoardError,
    SerialMotorBoard,
)

HANG_GUARD_S = 10.0
"""No call here should take more than a fraction of this; it only turns a hang into a failure."""


class FakeClock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def pty():
    with PtyBoard() as p:
        yield p


REPLY_S = 0.5
"""Reply timeout where a reply is expected: generous, so a loaded host never misses one."""


def connect(pty: PtyBoard, **kw) -> SerialMotorBoard:
    return SerialMotorBoard(pty.port, reply_timeout=kw.pop("reply_timeout", REPLY_S), **kw)


# ------------------------------------------------------------------ the line itself


def test_a_line_is_its_body_and_the_xor_checksum_in_two_hex_digits():
    assert frame("R") == b"R*52\n"  # 'R' is 0x52
    body = "S 1.000 -2.500 0.000"
    assert frame(body) == body.encode() + b"*%02X\n" % checksum(body.encode())
    assert unframe(frame(body)) == body
    assert unframe(frame(body).replace(b"\n", b"\r\n")) == body


def test_every_single_bit_flip_of_a_line_is_rejected():
    good = frame("W 12.345 -0.500 3.000")[:-1]  # without the newline
    for i in range(len(good)):
        for bit in range(7):  # ASCII: the eighth bit makes it non-printable anyway
            bad = bytearray(good)
            bad[i] ^= 1 << bit
            if bytes(bad).rstrip(b"\r\n") != bytes(bad):
                continue  # a flip into a line end cuts the line: another line altogether
            with pytest.raises(LineError):
                unframe(bytes(bad))


@pytest.mark.parametrize(
    "line",
    [b"R\n", b"R*5\n", b"R*52X\n", b"R*zz\n", b"*00\n", b"\x00*00\n", b"R" * MAX_LINE + b"*00\n"],
)
def test_malformed_lines_are_rejected(line):
    with pytest.raises(LineError):
        unframe(line)


# ------------------------------------------------------------------ over the pty


def test_wheel_speeds_round_trip_within_the_protocols_resolution(pty):
    b = connect(pty)
    assert b.board_version == "tribots-board 1"
    for w in [(1.2344, -3.0, 999.9994), (-0.0004, 0.0006, -1000.0), (0.0, 0.0, 0.0)]:
        b.set_wheel_speeds(w)
        got = b.wheel_speeds()
        assert got == pytest.approx(w, abs=SPEED_RESOLUTION / 2 + 1e-12)
        assert pty.board.speeds == got
    b.stop()
    assert b.wheel_speeds() == (0.0, 0.0, 0.0) and pty.board.counts["stops"] == 1
    assert b.stats()["garbage"] == b.stats()["timeouts"] == 0


def test_a_set_point_the_line_cannot_carry_is_refused_before_it_is_sent(pty):
    b = connect(pty)
    for w in [(math.nan, 0.0, 0.0), (0.0, 1000.001, 0.0), (0.0, 0.0, -math.inf)]:
        with pytest.raises(ValueError, match="wheel speed"):
            b.set_wheel_speeds(w)
    assert pty.board.counts["setpoints"] == 0


def test_set_timeout_reaches_the_board(pty):
    b = connect(pty)
    b.set_timeout(0.15)
    assert pty.board.timeout_s == pytest.approx(0.15)
    with pytest.raises(ValueError, match="board timeout"):
        b.set_timeout(0.0004)  # rounds to 0 ms


def test_a_silent_board_is_detected_counted_and_its_wheels_unknown(pty):
    clock = FakeClock()
    b = connect(pty, reply_timeout=0.02, clock=clock)
    b.set_wheel_speeds((1.0, 2.0, 3.0))
    pty.board.mode = "silent"
    t = time.monotonic()
    for _i in range(SILENT_AFTER):
        assert not b.silent
        assert all(math.isnan(x) for x in b.wheel_speeds())
    assert time.monotonic() - t < HANG_GUARD_S
    assert b.silent and b.stats()["timeouts"] == SILENT_AFTER
    # silent: asked only every SILENT_PROBE_S, so waiting cannot eat the bridge's cycle
    clock.t += SILENT_PROBE_S - 0.001
    b.set_wheel_speeds((1.0, 2.0, 3.0))
    assert all(math.isnan(x) for x in b.wheel_speeds())
    assert b.stats()["skipped_while_silent"] == 2 and b.stats()["timeouts"] == SILENT_AFTER
    clock.t += 0.001  # the probe goes out: still silent, the next probe a period later
    assert all(math.isnan(x) for x in b.wheel_speeds())
    assert b.stats()["timeouts"] == SILENT_AFTER + 1
    pty.board.mode = "normal"  # it answers again: known again, no longer silent
    b.reply_timeout = REPLY_S
    assert all(math.isnan(x) for x in b.wheel_speeds())  # not asked yet
    clock.t += SILENT_PROBE_S
    assert b.wheel_speeds() == (1.0, 2.0, 3.0) and not b.silent
    assert b.wheel_speeds() == (1.0, 2.0, 3.0)


def test_no_board_at_all_is_a_clear_error(pty):
    pty.board.mode = "silent"
    t = time.monotonic()
    with pytest.raises(MotorBoardError, match=r"^no motor board answers on /dev/"):
        SerialMotorBoard(pty.port, hello_timeout=0.05)
    assert time.monotonic() - t < HANG_GUARD_S


def test_a_wrong_device_is_refused_with_what_it_said(pty):
    pty.board.mode = "wrong_device"
    with pytest.raises(MotorBoardError) as e:
        connect(pty, reply_timeout=0.1, hello_timeout=0.1)
    msg = str(e.value)
    assert msg.startswith(f"not a tribots motor board: {pty.port} answered b'+++ATH0 OK")
    assert "\n" not in msg


class OtherBoard(FakeBoard):
    """A device that speaks the framing but is something else."""

    def _answer(self, f):
        return "V gps-receiver 7" if f[0] == "V" else super()._answer(f)


def test_a_device_with_the_framing_but_another_name_is_refused():
    with PtyBoard(OtherBoard()) as p, pytest.raises(MotorBoardError) as e:
        connect(p)
    assert str(e.value) == (
        f"not a tribots motor board: {p.port} answered 'V gps-receiver 7' to the version query"
    )


def test_a_port_that_is_not_there_is_a_clear_error(tmp_path):
    with pytest.raises(MotorBoardError, match=r"^cannot open the motor board's port .*ttyNONE"):
        SerialMotorBoard(str(tmp_path / "ttyNONE"))


def test_garbage_before_the_reply_is_dropped_counted_and_the_reply_used(pty):
    b = connect(pty)
    b.set_wheel_speeds((4.0, -5.0, 6.0))
    pty.board.mode = "garbage"
    for n in range(1, 4):
        assert b.wheel_speeds() == (4.0, -5.0, 6.0)
        assert b.stats()["garbage"] == n
    assert b.stats()["timeouts"] == 0


class NoisyBoard(FakeBoard):
    """Sends a long run of bytes without a newline, then the reply."""

    def _reply(self, body):
        return b"\x7f" * (3 * MAX_LINE) + b"\n" + super()._reply(body)


def test_a_run_of_noise_without_a_newline_is_dropped_and_the_line_resynchronises():
    with PtyBoard(NoisyBoard()) as p:
        b = connect(p)
        b.set_wheel_speeds((1.5, 0.0, -1.5))
        assert b.wheel_speeds() == (1.5, 0.0, -1.5)
        assert b.stats()["garbage"] >= 3  # hello, S and R each came after noise


def test_a_reply_with_a_checksum_off_by_one_bit_is_rejected(pty):
    b = connect(pty)
    b.set_wheel_speeds((1.0, 1.0, 1.0))
    pty.board.mode = "flip_checksum"
    assert all(math.isnan(x) for x in b.wheel_speeds())
    assert b.stats()["garbage"] == 1 and b.stats()["timeouts"] == 1
    pty.board.mode = "normal"
    assert b.wheel_speeds() == (1.0, 1.0, 1.0)


def test_a_request_the_board_refuses_is_counted():
    class Refusing(FakeBoard):
        def _answer(self, f):
            return "ERR motor 2 overheated" if f[0] == "S" else super()._answer(f)

    with PtyBoard(Refusing()) as p:
        b = connect(p)
        t = time.monotonic()
        b.set_wheel_speeds((1.0, 0.0, 0.0))
        assert b.stats()["board_errors"] == 1 and b.stats()["timeouts"] == 0
        assert time.monotonic() - t < REPLY_S  # an ERR is the reply: no waiting for more


# ------------------------------------------------------------------ the board's own timeout


def test_the_boards_timeout_stops_the_wheels_when_the_bridge_dies():
    clock = FakeClock(50.0)
    with PtyBoard(FakeBoard(clock)) as p:
        b = connect(p)
        b.set_timeout(0.15)
        b.set_wheel_speeds((10.0, -10.0, 10.0))  # the last set-point, at t = 50.0
        del b  # the bridge is gone: nothing more is sent
        clock.t = 50.149  # just inside: still running
        p.board.tick()
        assert p.board.speeds == (10.0, -10.0, 10.0)
        clock.t = 50.151  # just past: the board stopped them by itself
        p.board.tick()
        assert p.board.speeds == (0.0, 0.0, 0.0)
        assert p.board.counts["timeout_stops"] == 1


def test_each_set_point_restarts_the_boards_timeout():
    clock = FakeClock(0.0)
    with PtyBoard(FakeBoard(clock)) as p:
        b = connect(p)
        b.set_timeout(0.15)
        for _k in range(5):  # a set-point every 100 ms keeps the wheels running
            b.set_wheel_speeds((1.0, 1.0, 1.0))
            clock.t += 0.1
            p.board.tick()
            assert p.board.running
        clock.t += 0.051
        p.board.tick()
        assert not p.board.running


# ------------------------------------------------------------------ a lost port


def test_a_lost_port_is_counted_reopened_with_backoff_and_the_timeout_set_again(tmp_path):
    clock = FakeClock(0.0)
    link = tmp_path / "ttyBOARD"  # the port's stable name, as a udev rule gives one
    first = PtyBoard()
    os.symlink(first.port, link)
    b = SerialMotorBoard(str(link), reply_timeout=REPLY_S, clock=clock)
    b.set_timeout(0.15)
    b.set_wheel_speeds((2.0, 2.0, 2.0))
    first.hang_up()  # the cable is pulled
    assert all(math.isnan(x) for x in b.wheel_speeds())
    assert b.stats()["port_lost"] == 1 and not b.connected
    b.set_wheel_speeds((2.0, 2.0, 2.0))  # within the first backoff (0.1 s): no attempt
    assert b.stats()["skipped_while_lost"] == 1 and b.stats()["reconnect_failures"] == 0
    clock.t = 0.1  # the port is still gone: one failed attempt, the backoff doubles
    assert all(math.isnan(x) for x in b.wheel_speeds())
    assert b.stats()["reconnect_failures"] == 1
    with PtyBoard() as second:  # plugged in again
        link.unlink()
        os.symlink(second.port, link)
        clock.t = 0.1 + 0.199  # just inside the doubled backoff: no attempt yet
        assert all(math.isnan(x) for x in b.wheel_speeds())
        assert b.stats()["reconnects"] == 0
        clock.t = 0.1 + 0.2
        b.set_wheel_speeds((3.0, -3.0, 3.0))
        assert b.stats()["reconnects"] == 1 and b.connected
        assert second.board.timeout_s == pytest.approx(0.15)  # set again on the new board
        assert b.wheel_speeds() == (3.0, -3.0, 3.0)
        b.close()


def test_unknown_wheel_speeds_give_no_frame_and_the_bridge_counts_it():
    from drivers.robot.backends import SensorsUnavailable
    from drivers.robot.bridge import Bridge
    from drivers.robot.hardware import FixedLocalisation, HardwareBackend

    with PtyBoard() as p:
        b = connect(p)
        hw = HardwareBackend(b, FixedLocalisation())
        assert hw.read().odometry == pytest.approx((0.0, 0.0, 0.0))
        p.board.mode = "silent"
        b.reply_timeout = 0.02
        with pytest.raises(SensorsUnavailable):
            hw.read()
        bridge = Bridge(hw, "inproc://unknown-wheels")
        bridge.peer = b"controller"
        bridge._send_frame()  # no socket needed: nothing is sent
        assert bridge.counts["sensors_unavailable"] == 1 and bridge.counts["frame"] == 0


def test_the_documented_example_line_is_what_the_code_sends():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "protocol.md").read_text()
    line = frame("S 12.500 -25.000 12.500").decode().strip()
    assert f"Example: `{line}`" in doc


@pytest.mark.parametrize(
    "request_line, says",
    [
        (b"S 1.000 2.000 3.000*00\n", "ERR bad line: checksum"),
        (frame("S 1.000 2.000"), "ERR 2 wheel speeds, not 3"),
        (frame("S 1.000 2.000 1000.001"), "ERR wheel speeds"),
        (frame("T 0"), "ERR timeout out of range"),
        (frame("T 60001"), "ERR timeout out of range"),
        (frame("Q"), "ERR unknown request"),
    ],
)
def test_the_fake_board_answers_a_bad_request_with_a_framed_err(request_line, says):
    board = FakeBoard(FakeClock())
    reply = board.handle(request_line)
    assert unframe(reply).startswith(says)
    assert board.speeds == (0.0, 0.0, 0.0) and board.timeout_s is None


def test_the_fake_boards_timeout_range_is_the_protocols():
    board = FakeBoard(FakeClock())
    assert unframe(board.handle(frame("T 1"))) == "OK" and board.timeout_s == 0.001
    assert unframe(board.handle(frame("T 60000"))) == "OK" and board.timeout_s == 60.0
    with pytest.raises(ValueError, match="mode must be one of"):
        board.mode = "asleep"
