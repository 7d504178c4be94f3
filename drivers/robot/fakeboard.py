"""A fake motor board on a pseudo-terminal: the far end of :mod:`drivers.robot.boardline`, for
the serial backend's tests and the fake-robot starter (``examples/fake_robot``).

:class:`FakeBoard` answers each request as a board's firmware would (its wheels follow the
set-points at once) and applies its own timeout: when no set-point has come for ``T`` ms it
stops the wheels. Its clock is injectable, so the timeout can be tested without waiting. It can
be told to go silent, to send a garbage line before each reply, to flip a bit of its replies'
checksums, or to be another device altogether; and it can play a miswired robot for
``tribots robot check``: ``wheel_response`` is what it measures per unit of each wheel's
set-point (-1 a reversed encoder, 0.7 a wrong gear ratio, 0 a dead motor). :class:`PtyBoard`
runs one on the master side of ``os.openpty()`` in a thread; ``port`` is the slave's path,
which pyserial opens like any serial device.
"""

import os
import select
import threading
import time
import tty
from collections import Counter
from collections.abc import Callable

from drivers.robot.boardline import (
    BOARD_NAME,
    BOARD_VERSION,
    MAX_LINE,
    TIMEOUT_MS_RANGE,
    LineError,
    frame,
    parse_speeds,
    unframe,
)

MODES = ("normal", "silent", "garbage", "flip_checksum", "wrong_device")
Wheels = tuple[float, float, float]


class FakeBoard:
    """The protocol and state of a board, without the port (``handle`` a line, ``tick``)."""

    def __init__(
        self,
        clock: Callable[[], float] = time.monotonic,
        wheel_response: Wheels = (1.0, 1.0, 1.0),
    ) -> None:
        self.clock = clock
        self.wheel_response = wheel_response
        """The measured speed (``R``) per unit of each wheel's set-point: 1 a healthy wheel.
        The wheels' state (``speeds``, what the fake robot's world moves by) is the set-point."""
        self._mode = "normal"
        self.speeds: Wheels = (0.0, 0.0, 0.0)
        self.timeout_s: float | None = None
        """The board's own timeout, once the host set it (None: never stops by itself)."""
        self.last_setpoint: float | None = None
        self.last_drive: str | None = None
        """The last request that set the wheels: ``S ...`` (its speeds) or ``X``."""
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    @property
    def mode(self) -> str:
        """One of :data:`MODES`: how the board misbehaves (``normal``: it does not)."""
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        if value not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {value!r}")
        self._mode = value

    @property
    def running(self) -> bool:
        return any(s != 0.0 for s in self.speeds)

    def tick(self) -> bool:
        """Apply the board's own timeout now; True if it stopped the wheels."""
        with self._lock:
            if self.timeout_s is None or self.last_setpoint is None or not self.running:
                return False
            if self.clock() - self.last_setpoint > self.timeout_s:
                self.speeds = (0.0, 0.0, 0.0)
                self.counts["timeout_stops"] += 1
                return True
            return False

    def handle(self, line: bytes) -> bytes:
        """The bytes the board sends back for one received line (maybe none)."""
        self.tick()
        with self._lock:
            self.counts["lines"] += 1
            if self.mode == "silent":
                return b""
            if self.mode == "wrong_device":
                return b"+++ATH0 OK\r\n"
            try:
                body = unframe(line)
            except LineError as e:
                self.counts["bad_lines"] += 1
                return self._reply(f"ERR bad line: {e}"[: MAX_LINE - 5])
            return self._reply(self._answer(body.split(" ")))

    def _answer(self, f: list[str]) -> str:
        tag, args = f[0], f[1:]
        if tag == "V" and not args:
            return f"V {BOARD_NAME} {BOARD_VERSION}"
        if tag == "S":
            try:
                w = parse_speeds(args)
            except LineError as e:
                return f"ERR {e}"[:60]
            self.speeds = w
            self.last_drive = " ".join(f)
            self.last_setpoint = self.clock()
            self.counts["setpoints"] += 1
            return "OK"
        if tag == "R" and not args:
            measured = (s * k for s, k in zip(self.speeds, self.wheel_response, strict=True))
            return "W " + " ".join(f"{m + 0.0:.3f}" for m in measured)
        if tag == "X" and not args:
            self.speeds = (0.0, 0.0, 0.0)
            self.last_drive = "X"
            self.counts["stops"] += 1
            return "OK"
        if tag == "T" and len(args) == 1 and args[0].isdigit():
            ms = int(args[0])
            if not TIMEOUT_MS_RANGE[0] <= ms <= TIMEOUT_MS_RANGE[1]:
                return "ERR timeout out of range"
            self.timeout_s = ms / 1000
            return "OK"
        return "ERR unknown request"

    def _reply(self, body: str) -> bytes:
        out = frame(body)
        if self.mode == "flip_checksum":
            out = out[:-2] + bytes([out[-2] ^ 0x01]) + b"\n"  # one bit of the last hex digit
        if self.mode == "garbage":
            out = b"\x00\xffnoise*ZZ\n" + out
        return out


class PtyBoard:
    """A :class:`FakeBoard` serving the master end of a pseudo-terminal pair in a thread.

    ``port`` is the slave's device path (``/dev/pts/N``), for pyserial. ``hang_up()`` closes
    the pair, as pulling the cable does; use it as a context manager or ``close()`` it.
    """

    def __init__(self, board: FakeBoard | None = None) -> None:
        self.board = board or FakeBoard()
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line editing: bytes pass as they are
        self.port = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="fake-board", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.master], [], [], 0.005)
                self.board.tick()
                if not ready:
                    continue
                data = os.read(self.master, 4096)
            except (OSError, ValueError):  # the pair was closed
                return
            if not data:
                return
            buf += data
            while (nl := buf.find(b"\n")) >= 0:
                line = bytes(buf[: nl + 1])
                del buf[: nl + 1]
                out = self.board.handle(line)
                if out:
                    try:
                        os.write(self.master, out)
                    except OSError:
                        return
            if len(buf) > 4 * MAX_LINE:  # never a newline: drop it, as firmware would
                self.board.counts["bad_lines"] += 1
                buf.clear()

    def send(self, data: bytes) -> None:
        """Bytes from the board unasked (noise on the line)."""
        os.write(self.master, data)

    def hang_up(self) -> None:
        """Close the pair: the port is gone (the host's next read or write fails)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.master = self.slave = -1

    close = hang_up

    def __enter__(self) -> "PtyBoard":
        return self

    def __exit__(self, *exc: object) -> None:
        self.hang_up()
