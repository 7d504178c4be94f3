"""The real motor board over a serial port: a :class:`~drivers.robot.hardware.MotorBoard` that
speaks the line protocol of :mod:`drivers.robot.boardline` through pyserial.

What it promises the bridge: no call blocks longer than about one reply timeout; a board that
is not there, or a device that is not a tribots board, is refused at start with one line
(``not a tribots motor board: ...``); after that nothing raises for a line fault. Garbage
lines are dropped and counted and the next good reply is used; a request without a reply in
time is counted (three in a row: the board is *silent*, its wheel speeds unknown); a port
that vanishes (a USB cable pulled: ``OSError``) is closed, counted, and reopened with backoff
(0.1 s doubling to 2 s), the wheel speeds unknown meanwhile. A silent board is asked only
every 0.2 s, so that the bridge keeps its cycle. Unknown wheel speeds are NaN,
which :class:`~drivers.robot.hardware.HardwareBackend` turns into no frame for that cycle.
The board's own timeout (``set_timeout``) is set again on every reconnect.
"""

import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from drivers.robot.boardline import (
    BOARD_NAME,
    BOARD_VERSION,
    MAX_LINE,
    TIMEOUT_MS_RANGE,
    LineError,
    format_speeds,
    frame,
    parse_speeds,
    unframe,
)

try:  # a vanished pty or USB adapter can fail a flush with termios.error, not OSError
    from termios import error as _TermiosError
except ImportError:  # pragma: no cover - not on POSIX
    _TermiosError = OSError  # type: ignore[misc,assignment]

log = logging.getLogger(__name__)
PORT_ERRORS = (OSError, _TermiosError)
"""What a port that went away raises (pyserial's SerialException is an OSError)."""

Wheels = tuple[float, float, float]
UNKNOWN: Wheels = (math.nan, math.nan, math.nan)
"""The wheel speeds of a board that does not answer (port lost, silent)."""
SILENT_AFTER = 3
"""Requests in a row without a reply after which the board counts as silent."""
SILENT_PROBE_S = 0.2
"""A silent board is asked once this often (the other requests are not sent), so that waiting
for replies that do not come cannot eat the bridge's 40 ms cycle."""
BACKOFF_S = (0.1, 2.0)
"""First and longest wait between attempts to reopen a lost port."""


STAT_KEYS = ("garbage", "timeouts", "board_errors", "port_lost", "reconnects",
             "reconnect_failures", "skipped_while_lost", "skipped_while_silent")  # fmt: skip
"""What :meth:`SerialMotorBoard.stats` counts."""


class MotorBoardError(OSError):
    """The motor board cannot be used: not there, not answering, or not a tribots board."""


WRITE_TIMEOUT_S = 0.1
"""A write that cannot go out for this long fails (pyserial checks it after each write, so a
very short one would fail writes that went out on a loaded host)."""


def open_serial(port: str, baud: int, timeout: float) -> Any:
    """The port, opened by pyserial (a device path, or a URL such as ``loop://``); reads
    return after ``timeout`` at the latest."""
    import serial

    return serial.serial_for_url(
        port, baudrate=baud, timeout=timeout, write_timeout=WRITE_TIMEOUT_S
    )


class SerialMotorBoard:
    """The three wheels' motor board on a serial port (module docstring)."""

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        *,
        reply_timeout: float = 0.02,
        hello_timeout: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        opener: Callable[[str, int, float], Any] = open_serial,
    ) -> None:
        if not (0.0 < reply_timeout <= 1.0):
            raise ValueError(f"reply_timeout must be in (0, 1] s, got {reply_timeout!r}")
        self.port = port
        self.baud = baud
        self.reply_timeout = reply_timeout
        self.hello_timeout = max(hello_timeout, reply_timeout)
        self.clock = clock
        """For the reconnect backoff only (reads time out on the real clock, as the port does)."""
        self.opener = opener
        self.counts: Counter[str] = Counter()
        self.board_version = ""
        self.silent = False
        self._ser: Any = None
        self._buf = bytearray()
        self._missed = 0
        self._timeout_ms: int | None = None
        self._backoff = BACKOFF_S[0]
        self._next_attempt = -math.inf
        self._next_probe = -math.inf
        self._connect()

    @classmethod
    def from_connection(cls, conn: Any, **kw: Any) -> "SerialMotorBoard":
        """The board a robot file's ``[board]`` describes
        (:class:`~drivers.robot.description.BoardConnection`: port, baud, timeouts)."""
        return cls(conn.port, conn.baud, reply_timeout=conn.reply_timeout_s,
                   hello_timeout=conn.hello_timeout_s, **kw)  # fmt: skip

    # ------------------------------------------------------------------ MotorBoard

    def set_wheel_speeds(self, speeds: Wheels) -> None:
        body = "S " + format_speeds(speeds)  # a non-finite set-point: ValueError, nothing sent
        self._request(body, "OK")

    def wheel_speeds(self) -> Wheels:
        fields = self._request("R", "W")
        if fields is None:
            return UNKNOWN
        try:
            return parse_speeds(fields)
        except LineError:
            self.counts["garbage"] += 1
            return UNKNOWN

    def stop(self) -> None:
        self._request("X", "OK")

    def set_timeout(self, seconds: float) -> None:
        """The board stops the wheels by itself after ``seconds`` without a set-point."""
        ms = round(seconds * 1000)
        lo, hi = TIMEOUT_MS_RANGE
        if not lo <= ms <= hi:
            raise ValueError(f"board timeout must be from {lo} to {hi} ms, got {ms}")
        self._timeout_ms = ms
        self._request(f"T {ms}", "OK")

    def close(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            except PORT_ERRORS:
                pass
            self._ser = None

    @property
    def connected(self) -> bool:
        return self._ser is not None

    def stats(self) -> dict[str, Any]:
        """Counts of what went wrong on the line, for logs and the bridge's statistics."""
        counts = {k: self.counts[k] for k in STAT_KEYS}
        return {"port": self.port, "connected": self.connected, "silent": self.silent, **counts}

    # ------------------------------------------------------------------ the line

    def _connect(self) -> None:
        """Open the port and check that a tribots board answers; :class:`MotorBoardError`."""
        try:
            ser = self.opener(self.port, self.baud, min(self.reply_timeout / 4, 0.01))
        except (OSError, ValueError) as e:
            raise MotorBoardError(f"cannot open the motor board's port {self.port}: {e}") from None
        self._ser, self._buf = ser, bytearray()
        try:
            self._hello()
            ms = self._timeout_ms
            if ms is not None and self._request(f"T {ms}", "OK") is None:
                raise MotorBoardError(f"the motor board on {self.port} did not confirm its timeout")
        except BaseException:
            self.close()
            raise

    def _hello(self) -> None:
        heard: list[bytes] = []
        try:
            self._ser.reset_input_buffer()
            self._ser.write(frame("V"))
            fields = self._read_reply("V", self.hello_timeout, heard)
        except PORT_ERRORS as e:
            raise MotorBoardError(f"the motor board's port {self.port} failed: {e}") from None
        if fields is None:
            if heard:
                raise MotorBoardError(
                    f"not a tribots motor board: {self.port} answered {heard[0][:40]!r} to the "
                    "version query"
                )
            raise MotorBoardError(
                f"no motor board answers on {self.port}: no reply to the version query within "
                f"{self.hello_timeout * 1000:.0f} ms (wrong port or baud rate, board off?)"
            )
        if len(fields) != 2 or fields[0] != BOARD_NAME:
            raise MotorBoardError(
                f"not a tribots motor board: {self.port} answered {' '.join(['V', *fields])!r} "
                "to the version query"
            )
        if fields[1] != str(BOARD_VERSION):
            raise MotorBoardError(
                f"the motor board on {self.port} speaks line protocol {fields[1]!r}; this host "
                f"speaks {BOARD_VERSION}"
            )
        self.board_version = f"{fields[0]} {fields[1]}"
        self._missed, self.silent = 0, False

    def _request(self, body: str, expect: str) -> list[str] | None:
        """Send one request; the reply's fields after ``expect``, or None (no reply in time,
        an ``ERR``, or the port lost: each counted)."""
        if self._ser is None and not self._reconnect():
            self.counts["skipped_while_lost"] += 1
            return None
        if self.silent and self.clock() < self._next_probe:
            self.counts["skipped_while_silent"] += 1
            return None
        timeouts = self.counts["timeouts"]
        try:
            self._ser.reset_input_buffer()  # a late reply to an earlier request is not this one's
            self._ser.write(frame(body))
            fields = self._read_reply(expect, self.reply_timeout)
        except PORT_ERRORS as e:
            self._lost(e)
            return None
        if fields is None and self.counts["timeouts"] == timeouts:
            return None  # the board answered ERR: it is there, and said no
        if fields is None:
            self._missed += 1
            if self._missed >= SILENT_AFTER and not self.silent:
                self.silent = True
                log.warning("motor board on %s silent: no reply to %d requests in a row; "
                            "asking again every %.1f s", self.port, self._missed,
                            SILENT_PROBE_S)  # fmt: skip
            if self.silent:
                self._next_probe = self.clock() + SILENT_PROBE_S
            return None
        if self.silent:
            log.info("motor board on %s answers again", self.port)
        self._missed, self.silent = 0, False
        return fields

    def _read_reply(
        self, expect: str, timeout: float, heard: list[bytes] | None = None
    ) -> list[str] | None:
        """Lines until one tagged ``expect`` (its other fields), an ``ERR`` (None, counted) or
        ``timeout`` (None, counted). Lines that fail their checksum or carry another tag are
        dropped and counted."""
        deadline = time.monotonic() + timeout
        while True:
            nl = self._buf.find(b"\n")
            if nl >= 0:
                line = bytes(self._buf[: nl + 1])
                del self._buf[: nl + 1]
                fields = self._parse(line, heard)
                if fields is None:
                    continue
                if fields[0] == expect:
                    return fields[1:]
                if fields[0] == "ERR":
                    self.counts["board_errors"] += 1
                    log.warning("motor board on %s refused a request: %s", self.port,
                                " ".join(fields))  # fmt: skip
                    return None
                if heard is not None:
                    heard.append(line)
                self.counts["garbage"] += 1
                continue
            if len(self._buf) >= MAX_LINE:  # no newline in sight: garbage, resynchronise
                if heard is not None:
                    heard.append(bytes(self._buf))
                self._buf.clear()
                self.counts["garbage"] += 1
                continue
            if time.monotonic() >= deadline:
                self.counts["timeouts"] += 1
                return None
            waiting = self._ser.in_waiting
            self._buf += self._ser.read(max(1, min(waiting, MAX_LINE)))

    def _parse(self, line: bytes, heard: list[bytes] | None) -> list[str] | None:
        try:
            return unframe(line).split(" ")
        except LineError:
            if heard is not None:
                heard.append(line)
            self.counts["garbage"] += 1
            return None

    # ------------------------------------------------------------------ a lost port

    def _lost(self, e: BaseException) -> None:
        self.counts["port_lost"] += 1
        log.warning("motor board on %s lost (%s); reopening with backoff", self.port, e)
        self.close()
        self._backoff = BACKOFF_S[0]
        self._next_attempt = self.clock() + self._backoff

    def _reconnect(self) -> bool:
        now = self.clock()
        if now < self._next_attempt:
            return False
        try:
            self._connect()
        except MotorBoardError as e:
            self.counts["reconnect_failures"] += 1
            self._backoff = min(self._backoff * 2, BACKOFF_S[1])
            self._next_attempt = now + self._backoff
            log.debug("motor board: reconnecting failed: %s", e)
            return False
        self.counts["reconnects"] += 1
        self._backoff = BACKOFF_S[0]
        log.info("motor board on %s back (%s)", self.port, self.board_version)
        return True
