"""Fixed byte layouts of the two messages of every cycle, frame and cmd: one struct call each way.

The encoder writes a frame or a command as msgpack in which every number has a slot of fixed
width (a float as float64 ``cb``, an integer as int64 ``d3``, a flag as ``c2``/``c3``) and the
keys stand in the documented order; any msgpack reader reads it as the same map. Written so, a
message of one *variant* (which of its optional parts it has: a frame's pose, ball, episode and
the episode's outcome, truth; a command's face) is always the same bytes but for its numbers.
:class:`Layout` packs such a message with one ``struct.pack`` and recognises one with a
``struct.unpack`` and a comparison of its literal bytes (the keys, the markers, the strings).

:func:`decode_fixed` is what :func:`drivers.protocol.decode.decode` tries first. A message in
none of the layouts (another writer's msgpack, an integer written short, a hostile message)
goes down the general path as before. What a layout takes passes the ranges of
:mod:`drivers.protocol.hot` slot by slot, so it never widens what is accepted:
``tests/test_protocol_layout.py`` checks that each layout decodes to what the general path makes
of the same bytes, and that bytes changed anywhere are refused here or read as it reads them.
"""

import struct
from collections.abc import Callable, Sequence
from functools import cache
from typing import Any, NamedTuple

import msgpack

from drivers.protocol.hot import _command, _drive, _episode, _frame, _sensor
from drivers.protocol.messages import (
    ACC_MAX_WIRE,
    HEADING_MAX,
    MAX_MESSAGE_BYTES,
    OMEGA_MAX_WIRE,
    OUTCOMES,
    POS_MAX,
    SEQ_MAX,
    T_MAX,
    VEL_MAX,
    Command,
    EpisodeInfo,
    Frame,
    Truth,
)
from tribots.core.records import maker
from tribots.core.types import DriveCommand

TRUE, FALSE = 0xC3, 0xC2
"""msgpack's true and false: a flag's slot holds one of the two."""


class Slot(NamedTuple):
    """A number's place in a layout: its struct code (``q`` int64, ``d`` float64, ``B`` a
    flag's byte), its range, and the name it has in the generated code."""

    code: str
    lo: float
    hi: float
    name: str


_WIDTH = {"q": 8, "d": 8, "B": 1}
_INT64_MAX = 2**63 - 1


class Layout:
    """One variant of a message: literal bytes and number slots.

    The literal bytes are checked all at once, as one integer under a mask (``literals``,
    ``mask``); the numbers are packed and unpacked by one ``struct.Struct`` that skips the
    literals (``x`` pads). :meth:`reader` and :meth:`writer` generate, for this layout, the
    function that reads a message's bytes and the one that writes them: the slots' checks
    written out in line, which a loop over the slots would cost three times over."""

    def __init__(self, items: Sequence[bytes | Slot]) -> None:
        merged: list[bytes | Slot] = []
        for item in items:  # adjacent literals as one
            if isinstance(item, bytes) and merged and isinstance(merged[-1], bytes):
                merged[-1] += item
            else:
                merged.append(item)
        fmt, template, mask = [">"], [], []
        slots: list[Slot] = []
        for item in merged:
            if isinstance(item, bytes):
                fmt.append(f"{len(item)}x")
                template.append(item)
                mask.append(b"\xff" * len(item))
            else:
                slots.append(item)
                fmt.append(item.code)
                zero = bytes(_WIDTH[item.code])
                template.append(zero)
                mask.append(zero)
        fmt, template, mask = "".join(fmt), b"".join(template), b"".join(mask)
        self.struct = struct.Struct(fmt)
        self.size = self.struct.size
        if self.size > MAX_MESSAGE_BYTES:
            raise ValueError(f"a layout of {self.size} bytes is over the message limit")
        self.template = template
        """The message's bytes with every number zero."""
        self.literals = int.from_bytes(template, "big")
        self.mask = int.from_bytes(mask, "big")
        self.slots = tuple(slots)

    def _checks(self) -> str:
        """The range tests of the slots; an int64 slot's top is its width's (a larger integer
        does not unpack, and does not pack: ``struct.error``)."""
        return " and ".join(
            f"{s.lo!r} <= {s.name}" if s.code == "q" and s.hi == _INT64_MAX
            else f"{s.lo!r} <= {s.name} <= {s.hi!r}"
            for s in self.slots
        )  # fmt: skip

    def reader(self, build: str, ns: dict[str, Any]) -> Callable[[bytes], Any]:
        """``read(data)``: the expression ``build`` of the slots' names (in ``ns``) if
        ``data`` (of ``self.size`` bytes) is this layout's with every number in range, else
        None. A NaN fails its range."""
        names = ", ".join(s.name for s in self.slots)
        src = (
            "def read(data):\n"
            "    if from_bytes(data, 'big') & MASK != LITERALS:\n"
            "        return None\n"
            f"    {names}, = unpack(data)\n"
            f"    if {self._checks()}:\n"
            f"        return {build}\n"
            "    return None\n"
        )
        return _define(src, "read", ns, self)

    def writer(self, params: str, prologue: str, ns: dict[str, Any]) -> Callable[..., bytes | None]:
        """``write(params)``: the message's bytes, or None if a number is out of range or an
        integer slot holds no ``int``; ``prologue`` (lines) sets each slot's name from the
        parameters (a wrong count or kind raises there: the caller takes that for None)."""
        ints = " and ".join(f"type({s.name}) is int" for s in self.slots if s.code == "q")
        names = ", ".join(s.name for s in self.slots)
        src = (
            f"def write({params}):\n"
            + "".join(f"    {line}\n" for line in prologue.strip().splitlines())
            + f"    if {ints or 'True'} and {self._checks()}:\n"
            f"        return (from_bytes(pack({names}), 'big') | LITERALS).to_bytes(SIZE, 'big')\n"
            "    return None\n"
        )
        return _define(src, "write", ns, self)


def _define(src: str, name: str, ns: dict[str, Any], layout: Layout) -> Callable[..., Any]:
    scope = {
        **ns,
        "from_bytes": int.from_bytes,
        "MASK": layout.mask,
        "LITERALS": layout.literals,
        "SIZE": layout.size,
        "unpack": layout.struct.unpack,
        "pack": layout.struct.pack,
    }
    exec(compile(src, f"<layout {name}>", "exec"), scope)
    fn = scope[name]
    fn.source = src  # what was generated, to read
    return fn


# ----------------------------------------------------------------------------- the items

Items = list[bytes | Slot]


@cache
def _lit(x: object) -> bytes:
    """msgpack of a key, a string or a small integer, as the general encoder writes it."""
    return msgpack.packb(x, use_bin_type=True)


def _int(name: str, lo: int) -> Items:
    return [b"\xd3", Slot("q", lo, SEQ_MAX, name)]


def _num(name: str, hi: float, lo: float | None = None) -> Items:
    return [b"\xcb", Slot("d", -hi if lo is None else lo, hi, name)]


def _vec(names: str, *his: float) -> Items:
    out: Items = [bytes([0x90 | len(his)])]
    for name, hi in zip(names.split(), his, strict=True):
        out += _num(name, hi)
    return out


def _flag(name: str) -> Items:
    return [Slot("B", FALSE, TRUE, name)]


_NIL = b"\xc0"
_P, _H, _V, _W, _A = POS_MAX, HEADING_MAX, VEL_MAX, OMEGA_MAX_WIRE, ACC_MAX_WIRE


def _map(pairs: list[tuple[str, bytes | Items]]) -> Items:
    out: Items = [bytes([0x80 | len(pairs)])]
    for key, value in pairs:
        out.append(_lit(key))
        out += [value] if isinstance(value, bytes) else value
    return out


FrameVariant = tuple[bool, bool, str | None, bool]
"""A frame's optional parts: pose, ball, the episode's outcome (None: no episode), truth."""

FRAME_VARIANTS: tuple[FrameVariant, ...] = tuple(
    (pose, ball, outcome, truth)
    for pose in (True, False)
    for ball in (True, False)
    for outcome in (*OUTCOMES, None)
    for truth in (False, True)
)


def frame_items(variant: FrameVariant, version: int) -> Items:
    """A frame's map, in the order of ``docs/protocol.md``."""
    pose, ball, outcome, truth = variant
    pairs: list[tuple[str, bytes | Items]] = [
        ("type", _lit("frame")),
        ("v", _lit(version)),
        ("seq", _int("seq", 0)),
        ("t", _num("t", T_MAX, 0.0)),
        ("robot_pose", _vec("p0 p1 p2", _P, _P, _H) if pose else _NIL),
        ("odometry", _vec("o0 o1 o2", _V, _V, _W)),
        ("ball", _vec("b0 b1", _P, _P) if ball else _NIL),
        ("motors_stopped", _flag("stopped")),
        ("cmd_seq", _int("cmd_seq", -1)),
    ]
    if outcome is not None:
        episode = [
            ("id", _int("e_id", 0)),
            ("cycle", _int("e_cycle", 0)),
            ("outcome", _lit(outcome)),
            ("time", _num("e_time", T_MAX, 0.0)),
            ("reset_seq", _int("e_reset", -1)),
        ]
        pairs.append(("episode", _map(episode)))  # type: ignore[arg-type]
    if truth:
        tr = [
            ("t", _num("tr_t", T_MAX, 0.0)),
            ("robot", _vec("r0 r1 r2 r3 r4 r5", _P, _P, _H, _V, _V, _W)),
            ("ball", _vec("tb0 tb1 tb2 tb3", _P, _P, _V, _V)),
        ]
        pairs.append(("truth", _map(tr)))  # type: ignore[arg-type]
    return _map(pairs)


def cmd_items(face: bool, version: int) -> Items:
    """A command's map, in the order of ``docs/protocol.md``."""
    return _map(
        [
            ("type", _lit("cmd")),
            ("v", _lit(version)),
            ("seq", _int("seq", 0)),
            ("t", _num("t", T_MAX, 0.0)),
            ("frame_seq", _int("frame_seq", -1)),
            ("ax", _num("ax", _A)),
            ("ay", _num("ay", _A)),
            ("brake", _flag("brake")),
            ("face", _vec("f0 f1", _P, _P) if face else _NIL),
        ]
    )


# ----------------------------------------------------------------------------- the code

_NS = {
    "frame": _frame,
    "sensor": _sensor,
    "episode": _episode,
    "truth": maker(Truth),
    "command": _command,
    "drive": _drive,
    "TRUE": TRUE,
    "FALSE": FALSE,
}

FRAME_PARAMS = "seq, t, robot_pose, odometry, ball, motors_stopped, cmd_seq, episode, truth"
CMD_PARAMS = "seq, t, frame_seq, cmd"


def _frame_code(variant: FrameVariant) -> tuple[str, str]:
    """The expression building a variant's frame from its slots, and the lines setting its
    slots from :data:`FRAME_PARAMS`."""
    pose, ball, outcome, truth = variant
    ep = f"episode(e_id, e_cycle, {outcome!r}, e_time, e_reset)" if outcome is not None else "None"
    tr = "truth(tr_t, (r0, r1, r2, r3, r4, r5), (tb0, tb1, tb2, tb3))" if truth else "None"
    build = (
        f"frame(sensor(seq, t, {'(p0, p1, p2)' if pose else 'None'}, (o0, o1, o2), "
        f"{'(b0, b1)' if ball else 'None'}, stopped == TRUE), cmd_seq, {ep}, {tr})"
    )
    lines = [
        "stopped = TRUE if motors_stopped is True else FALSE if motors_stopped is False else 0",
        "o0, o1, o2 = odometry",
    ]
    if pose:
        lines.append("p0, p1, p2 = robot_pose")
    if ball:
        lines.append("b0, b1 = ball")
    if outcome is not None:
        lines.append("e = episode")
        lines.append("e_id, e_cycle, e_time, e_reset = e.id, e.cycle, e.time, e.reset_seq")
    if truth:
        lines.append("tr_t = truth.t")
        lines.append("r0, r1, r2, r3, r4, r5 = truth.robot")
        lines.append("tb0, tb1, tb2, tb3 = truth.ball")
    return build, "\n".join(lines)


def _cmd_code(face: bool) -> tuple[str, str]:
    face_expr = "(f0, f1)" if face else "None"
    build = f"command(seq, drive(ax, ay, brake == TRUE, {face_expr}), frame_seq, t)"
    lines = [
        "ax, ay, b = cmd.ax, cmd.ay, cmd.brake",
        "brake = TRUE if b is True else FALSE if b is False else 0",
    ]
    if face:
        lines.append("f0, f1 = cmd.face")
    return build, "\n".join(lines)


class _Layouts:
    """Every layout of one protocol version: the writers by variant, the readers by size.
    Each function is generated the first time it is used (about a millisecond each; a run
    meets a few of the 42)."""

    def __init__(self, version: int) -> None:
        self.version = version
        self._frame_writers: dict[FrameVariant, Callable[..., bytes | None]] = {}
        self._cmd_writers: dict[bool, Callable[..., bytes | None]] = {}
        self.readers: dict[int, list[list[Any]]] = {}
        """size -> [[reader or None, layout, build expression], ...]"""
        self._frames = {v: Layout(frame_items(v, version)) for v in FRAME_VARIANTS}
        self._cmds = {face: Layout(cmd_items(face, version)) for face in (True, False)}
        for variant, layout in self._frames.items():
            build = _frame_code(variant)[0]
            self.readers.setdefault(layout.size, []).append([None, layout, build])
        for face, layout in self._cmds.items():
            self.readers.setdefault(layout.size, []).append([None, layout, _cmd_code(face)[0]])

    def frame_writer(self, variant: FrameVariant) -> Callable[..., bytes | None] | None:
        write = self._frame_writers.get(variant)
        if write is None:
            layout = self._frames.get(variant)
            if layout is None:
                return None
            write = layout.writer(FRAME_PARAMS, _frame_code(variant)[1], _NS)
            self._frame_writers[variant] = write
        return write

    def cmd_writer(self, face: bool) -> Callable[..., bytes | None]:
        write = self._cmd_writers.get(face)
        if write is None:
            write = self._cmds[face].writer(CMD_PARAMS, _cmd_code(face)[1], _NS)
            self._cmd_writers[face] = write
        return write


def _reader(entry: list[Any]) -> Callable[[bytes], Any]:
    entry[0] = read = entry[1].reader(entry[2], _NS)
    return read


@cache
def layouts(version: int) -> _Layouts:
    """The layouts of ``version``, made the first time they are asked for."""
    return _Layouts(version)


# ----------------------------------------------------------------------------- the calls

_WRONG = (TypeError, ValueError, AttributeError, struct.error)
"""What a field that does not fit a layout raises while it is written (a vector of the wrong
length, a string where a number goes): the caller's general path then says why."""


def decode_fixed(data: bytes, version: int) -> Frame | Command | None:
    """The frame or command ``data`` holds if it is in one of ``version``'s layouts with every
    number in range; else None (the general path decides)."""
    entries = layouts(version).readers.get(len(data))
    if entries is not None:
        for entry in entries:
            msg = (entry[0] or _reader(entry))(data)
            if msg is not None:
                return msg
    return None


def frame_bytes(
    seq: int,
    t: float,
    robot_pose: Sequence[float] | None,
    odometry: Sequence[float],
    ball: Sequence[float] | None,
    motors_stopped: bool,
    cmd_seq: int,
    episode: EpisodeInfo | None,
    truth: Truth | None,
    version: int,
) -> bytes | None:
    """A frame's bytes in its layout; None if a field does not fit it (the general encoder
    then decides, and says why it refuses)."""
    outcome = None if episode is None else episode.outcome
    variant = (robot_pose is not None, ball is not None, outcome, truth is not None)
    write = layouts(version).frame_writer(variant)  # type: ignore[arg-type]
    if write is None:
        return None
    try:
        return write(seq, t, robot_pose, odometry, ball, motors_stopped, cmd_seq, episode, truth)
    except _WRONG:
        return None


def cmd_bytes(seq: int, cmd: DriveCommand, frame_seq: int, t: float, version: int) -> bytes | None:
    """A command's bytes in its layout; None if a field does not fit it."""
    try:
        return layouts(version).cmd_writer(cmd.face is not None)(seq, t, frame_seq, cmd)
    except _WRONG:
        return None
