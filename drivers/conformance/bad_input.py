"""Bad input: the battery of messages every robot-side peer must drop and count, none
applied, and the two checks that send it (``bad_input_counted``, ``bad_input_survival``).

Each is named (the names appear in the ``bad_input_counted`` check's detail). The bad commands
carry seqs from ``link.seq + 1000`` up (and one at 2^64 - 1), so that a frame echoing one of
them shows it was taken.
"""

import math
from typing import Any

from drivers import protocol as P
from drivers.conformance.client import RawLink, frame_where, is_msg
from drivers.conformance.session import Result, Session
from tribots.core.types import DriveCommand

BAD_SEQ_OFFSET = 1000
"""The bad commands' seqs start this far above the link's last one."""


def bad_inputs(link: RawLink) -> list[tuple[str, bytes | list[bytes]]]:
    """Messages every peer must drop and count, with names; none may be applied."""
    base = link.seq + BAD_SEQ_OFFSET

    def cmd(seq: int, **over: Any) -> dict:
        d = P.to_wire(P.Command(seq, DriveCommand(1.0, 0.0), -1, 1.0), link.version)
        d.update(over)
        return d

    good = P.encode(P.Command(base + 99, DriveCommand(1.0, 0.0), -1, 1.0), link.version)
    missing = cmd(base + 5)
    del missing["ay"]
    nested: Any = 0.0
    for _ in range(100):
        nested = [nested]
    return [
        ("garbage bytes", b"\x00\xff\xc1 not msgpack \xc1"),
        ("empty message", b""),
        ("truncated", good[:-5]),
        ("trailing bytes", good + b"\x00"),
        ("oversized (10 kB)", P.pack({**cmd(base + 11), "pad": [0] * 10_000})),
        ("not a map", P.pack([1, 2, 3])),
        ("non-string key", P.pack({1: 2})),
        ("NaN acceleration", P.pack(cmd(base + 1, ax=math.nan))),
        ("infinite acceleration", P.pack(cmd(base + 2, ay=math.inf))),
        ("string for a number", P.pack(cmd(base + 3, ax="fast"))),
        ("bool for a number", P.pack(cmd(base + 4, ax=True))),
        ("missing field", P.pack(missing)),
        ("out of range", P.pack(cmd(base + 6, ax=1e6))),
        ("old protocol version", P.pack(cmd(base + 7, v=0))),
        ("unknown protocol version", P.pack(cmd(base + 8, v=99))),
        ("unknown type", P.pack({"type": "teleport", "v": link.version, "x": 1.0})),
        ("seq beyond 2^63", P.pack(cmd(2**64 - 1))),
        ("deep nesting", P.pack(cmd(base + 9, face=nested))),
        ("two-part message", [P.pack(cmd(base + 10)), b"x"]),
    ]


def bad_input_counted(s: Session) -> Result:
    link = s.link
    pseq = link.ping()
    got = link.wait(is_msg(P.Pong, seq=pseq), s.timeout, since=link.mark())
    d0 = got[1].dropped if got else None  # type: ignore[union-attr]
    battery = bad_inputs(link)
    s.bad_seqs = {link.seq + BAD_SEQ_OFFSET + k for k in range(100)} | {2**64 - 1}
    s.mark = mark = link.mark()
    for _, data in battery:
        link.raw(data)
    pseq = link.ping()
    got = link.wait(is_msg(P.Pong, seq=pseq), s.timeout, since=mark)
    d1 = got[1].dropped if got else None  # type: ignore[union-attr]
    counted = d0 is not None and d1 is not None and d1 - d0 >= len(battery)
    return counted, (
        f"{len(battery)} bad messages ({', '.join(n for n, _ in battery)}): the dropped count "
        f"in pongs went {d0} -> {d1}"
    )


def bad_input_survival(s: Session) -> Result:
    link = s.link
    last = link.command(DriveCommand(0.5, 0.0))
    got = link.wait(frame_where(lambda f: f.cmd_seq == last), s.timeout, since=s.mark)
    applied = [m.cmd_seq for _, m in link.log if isinstance(m, P.Frame) and m.cmd_seq in s.bad_seqs]
    ok = got is not None and not applied
    return ok, (
        "the peer goes on: none of the bad commands was taken, the next valid one was"
        if ok
        else f"after bad input: valid command taken {got is not None}, bad ones taken {applied}"
    )
