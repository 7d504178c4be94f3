"""The motor board's serial line protocol: checksummed ASCII lines, one reply per request.

A line is ``BODY*CK\\n``: ``BODY`` is printable ASCII, ``CK`` the XOR of its bytes as two
upper-case hex digits (as NMEA does). The host sends a request, the board answers with one line::

    V                 -> V tribots-board 1      hello: the board's name and protocol version
    S w1 w2 w3        -> OK                     wheel speed set-points, rad/s, 3 decimals
    R                 -> W w1 w2 w3             the measured wheel speeds
    X                 -> OK                     stop all wheels at once
    T ms              -> OK                     the board's own timeout (1..60000 ms)
    anything wrong    -> ERR reason

Both ends use this module: :mod:`drivers.robot.serialboard` (the host) and
:mod:`drivers.robot.fakeboard` (a board for tests and the starter). ``docs/protocol.md``
(section 15) has the same as a table, for a board's firmware.
"""

import math

BOARD_NAME = "tribots-board"
BOARD_VERSION = 1
MAX_LINE = 80
"""The longest line either end sends, newline included; a longer one is garbage."""
SPEED_DECIMALS = 3
SPEED_RESOLUTION = 10.0**-SPEED_DECIMALS
"""Wheel speeds travel rounded to this (rad/s)."""
SPEED_LIMIT = 1000.0
"""The largest wheel speed a line carries (rad/s)."""
TIMEOUT_MS_RANGE = (1, 60_000)


class LineError(ValueError):
    """A line that is not a valid line of the protocol (bad checksum, bad format)."""


def checksum(body: bytes) -> int:
    ck = 0
    for b in body:
        ck ^= b
    return ck


def frame(body: str) -> bytes:
    """``body`` as a line on the wire: ``BODY*CK\\n``."""
    raw = body.encode("ascii")
    return raw + b"*%02X\n" % checksum(raw)


def unframe(line: bytes) -> str:
    """The body of one line (without its newline); :class:`LineError` if it is not valid."""
    line = line.rstrip(b"\r\n")
    if len(line) + 1 > MAX_LINE:
        raise LineError(f"line longer than {MAX_LINE} bytes")
    body, star, ck = line.rpartition(b"*")
    if not star:
        raise LineError("no checksum (no '*')")
    if len(ck) != 2 or not all(c in b"0123456789ABCDEF" for c in ck):
        raise LineError(f"checksum {ck!r} is not two upper-case hex digits")
    if not all(32 <= b < 127 for b in body) or not body:
        raise LineError("body empty or not printable ASCII")
    if int(ck, 16) != checksum(body):
        raise LineError(f"checksum {ck.decode()} does not match {checksum(body):02X}")
    return body.decode("ascii")


def format_speeds(speeds: tuple[float, float, float]) -> str:
    for s in speeds:
        if not (math.isfinite(s) and abs(s) <= SPEED_LIMIT):
            raise ValueError(f"wheel speed {s!r} is not a finite number within ±{SPEED_LIMIT:g}")
    return " ".join(f"{s:.{SPEED_DECIMALS}f}" for s in speeds)


def parse_speeds(fields: list[str]) -> tuple[float, float, float]:
    """Three wheel speeds; :class:`LineError` if they are not three finite numbers in range."""
    if len(fields) != 3:
        raise LineError(f"{len(fields)} wheel speeds, not 3")
    try:
        w = tuple(float(f) for f in fields)
    except ValueError:
        raise LineError(f"wheel speeds {' '.join(fields)!r} are not numbers") from None
    if not all(math.isfinite(s) and abs(s) <= SPEED_LIMIT for s in w):
        raise LineError(f"wheel speeds {' '.join(fields)!r} out of range")
    return (w[0], w[1], w[2])
