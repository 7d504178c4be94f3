"""The wire protocol between the controller and a robot-side peer (``docs/protocol.md``).

Every message is one ZeroMQ frame holding one msgpack map with a ``type`` and a protocol
version ``v``. This module is the single place that knows the layout: the dataclasses below
are the decoded messages, :func:`encode` turns one into bytes, :func:`decode` turns bytes into
one and raises :class:`BadMessage` for anything that is not exactly a valid message: too big,
not msgpack, trailing bytes, wrong types, a non-finite or out-of-range number, an unknown
type or version. Nothing else is ever raised by :func:`decode`, whatever the input.

:class:`DropCounter` is how both sides count and log what they drop.
"""

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import msgpack

from tribots.core.types import DriveCommand, SensorFrame

PROTOCOL_VERSION = 1
"""The version this module speaks."""
SUPPORTED_VERSIONS = (1,)
"""Versions this side can speak; the handshake picks the highest one both sides have."""

MAX_MESSAGE_BYTES = 4096
"""Largest valid message; a longer one is dropped without being decoded."""
TRANSPORT_MAX_BYTES = 65536
"""``ZMQ_MAXMSGSIZE`` on every socket: a peer sending more is disconnected by libzmq."""
MAX_STR = 256
MAX_NAME = 64
MAX_LIST = 16

CYCLE_S = 0.04
"""The control cycle (s)."""
WATCHDOG_S = 0.1
"""The motors stop when no valid command has arrived for this long (s)."""
HEARTBEAT_S = 0.05
"""Each side sends something at least this often (a ping when it has nothing else)."""
LINK_TIMEOUT_S = 0.1
"""A peer that has sent nothing valid for this long is silent: the link is stale."""

# Ranges of the numbers on the wire (SI units).
SEQ_MAX = 2**63 - 1
T_MAX = 1e10
"""Clock readings (s) are in [0, T_MAX]."""
POS_MAX = 100.0
"""Positions (m) are within +-POS_MAX of the field centre."""
HEADING_MAX = 2.0 * math.pi
VEL_MAX = 20.0
"""Velocities (m/s) per axis."""
OMEGA_MAX_WIRE = 50.0
"""Heading rates (rad/s)."""
ACC_MAX_WIRE = 20.0
"""Commanded acceleration per axis (m/s^2); the robot side clips the magnitude to ``a_max``."""
CASE_COUNT_MAX = 1_000_000

OUTCOMES = ("running", "intercept", "contact", "timeout")
KINDS = ("sim", "robot")
MODES = ("realtime", "lockstep")
STATUS_REASONS = ("startup", "watchdog", "command", "bye", "replaced")
ERROR_CODES = ("version", "hello_required", "unsupported", "replaced", "bad_reset")

CONTROLLER_ACCEPTS = frozenset({"welcome", "frame", "status", "ping", "pong", "error"})
"""Message types a controller takes from the robot side."""
ROBOT_ACCEPTS = frozenset({"hello", "cmd", "ping", "pong", "reset", "bye"})
"""Message types a robot side takes from the controller."""


class BadMessage(Exception):
    """A message that is dropped: ``reason`` is a short code, ``detail`` says what was wrong.

    Reasons: ``size``, ``decode``, ``structure``, ``version``, ``type``, ``field``, ``range``,
    ``unexpected`` (valid, but not allowed from this peer or now), ``multipart``, ``peer``
    (from a peer that has not said hello), ``order`` (a frame older than the last one).
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# ----------------------------------------------------------------------------- messages


@dataclass(frozen=True, slots=True)
class Hello:
    """Controller -> robot: open (or re-open) a session."""

    versions: tuple[int, ...] = SUPPORTED_VERSIONS
    name: str = "tribots"
    truth: bool = False
    """Ask a simulator to include the true state in frames (sim-only, for evaluation)."""


@dataclass(frozen=True, slots=True)
class SimInfo:
    """What a simulator tells about itself in its welcome (sim-only)."""

    preset: str
    v_max: float
    command_delay_cycles: int
    observation_delay_cycles: int
    noisy: bool
    max_time: float


@dataclass(frozen=True, slots=True)
class Welcome:
    """Robot -> controller: the session is open; the robot side's parameters."""

    version: int
    name: str
    kind: str
    mode: str
    cycle_s: float = CYCLE_S
    watchdog_s: float = WATCHDOG_S
    heartbeat_s: float = HEARTBEAT_S
    max_bytes: int = MAX_MESSAGE_BYTES
    a_max: float = 4.0
    capabilities: tuple[str, ...] = ()
    sim: SimInfo | None = None


@dataclass(frozen=True, slots=True)
class EpisodeInfo:
    """Where a simulated episode stands (sim-only)."""

    id: int
    cycle: int
    outcome: str
    time: float
    reset_seq: int = -1
    """Seq of the reset message that started this episode, -1 if none did."""


@dataclass(frozen=True, slots=True)
class Truth:
    """The true state now, for evaluation only (sim-only; a controller must not use it)."""

    t: float
    robot: tuple[float, float, float, float, float, float]
    """x, y (m), heading (rad), vx, vy (m/s), omega (rad/s)."""
    ball: tuple[float, float, float, float]
    """x, y (m), vx, vy (m/s)."""


@dataclass(frozen=True, slots=True)
class Frame:
    """Robot -> controller: one cycle's sensor readings."""

    sensor: SensorFrame
    cmd_seq: int = -1
    """Seq of the last valid command the robot side took, -1 if none yet."""
    episode: EpisodeInfo | None = None
    truth: Truth | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """Controller -> robot: the drive command for the coming cycle."""

    seq: int
    cmd: DriveCommand
    frame_seq: int = -1
    """Seq of the frame this command answers, -1 if none (e.g. a stop while stale)."""
    t: float = 0.0
    """Controller clock when sent (s)."""


@dataclass(frozen=True, slots=True)
class Status:
    """Robot -> controller: the motors stopped or started again."""

    t: float
    motors_stopped: bool
    reason: str
    cmd_seq: int = -1


@dataclass(frozen=True, slots=True)
class Ping:
    seq: int
    t: float = 0.0


@dataclass(frozen=True, slots=True)
class Pong:
    seq: int
    t: float = 0.0
    dropped: int = 0
    """How many bad messages the answering side has dropped so far."""


@dataclass(frozen=True, slots=True)
class InitialState:
    robot: tuple[float, float, float, float, float, float]
    """x, y, heading, vx, vy, omega."""
    ball: tuple[float, float, float, float]
    """x, y, vx, vy."""


@dataclass(frozen=True, slots=True)
class CaseRef:
    """Test case ``index`` of ``make_cases(preset, count, seed)`` on the simulator."""

    seed: int
    count: int
    index: int


@dataclass(frozen=True, slots=True)
class Reset:
    """Controller -> simulator: start a new episode (sim-only capability ``reset``)."""

    seq: int
    state: InitialState | None = None
    case: CaseRef | None = None


@dataclass(frozen=True, slots=True)
class Error:
    """Either way, answering a message that cannot be served."""

    code: str
    message: str = ""
    versions: tuple[int, ...] = SUPPORTED_VERSIONS
    ref_seq: int = -1


@dataclass(frozen=True, slots=True)
class Bye:
    """Controller -> robot: the controller leaves; the motors stop now."""


Message = Hello | Welcome | Frame | Command | Status | Ping | Pong | Reset | Error | Bye

_TYPE_OF: dict[type, str] = {
    Hello: "hello",
    Welcome: "welcome",
    Frame: "frame",
    Command: "cmd",
    Status: "status",
    Ping: "ping",
    Pong: "pong",
    Reset: "reset",
    Error: "error",
    Bye: "bye",
}


# ----------------------------------------------------------------------------- encoding


def _vec(v: tuple[float, ...] | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def to_wire(msg: Message, version: int = PROTOCOL_VERSION) -> dict[str, Any]:
    """The msgpack map of ``msg``."""
    kind = _TYPE_OF[type(msg)]
    d: dict[str, Any] = {"type": kind, "v": version}
    if isinstance(msg, Hello):
        d.update(versions=list(msg.versions), name=msg.name, truth=msg.truth)
    elif isinstance(msg, Welcome):
        d.update(
            v=msg.version,
            name=msg.name,
            kind=msg.kind,
            mode=msg.mode,
            cycle_s=float(msg.cycle_s),
            watchdog_s=float(msg.watchdog_s),
            heartbeat_s=float(msg.heartbeat_s),
            max_bytes=msg.max_bytes,
            a_max=float(msg.a_max),
            capabilities=list(msg.capabilities),
        )
        if msg.sim is not None:
            s = msg.sim
            d["sim"] = {
                "preset": s.preset,
                "v_max": float(s.v_max),
                "command_delay_cycles": s.command_delay_cycles,
                "observation_delay_cycles": s.observation_delay_cycles,
                "noisy": s.noisy,
                "max_time": float(s.max_time),
            }
    elif isinstance(msg, Frame):
        f = msg.sensor
        d.update(
            seq=f.seq,
            t=float(f.t),
            robot_pose=_vec(f.robot_pose),
            odometry=_vec(f.odometry),
            ball=_vec(f.ball),
            motors_stopped=bool(f.motors_stopped),
            cmd_seq=msg.cmd_seq,
        )
        if msg.episode is not None:
            e = msg.episode
            d["episode"] = {
                "id": e.id,
                "cycle": e.cycle,
                "outcome": e.outcome,
                "time": float(e.time),
                "reset_seq": e.reset_seq,
            }
        if msg.truth is not None:
            tr = msg.truth
            d["truth"] = {"t": float(tr.t), "robot": _vec(tr.robot), "ball": _vec(tr.ball)}
    elif isinstance(msg, Command):
        c = msg.cmd
        d.update(
            seq=msg.seq,
            t=float(msg.t),
            frame_seq=msg.frame_seq,
            ax=float(c.ax),
            ay=float(c.ay),
            brake=bool(c.brake),
            face=_vec(c.face),
        )
    elif isinstance(msg, Status):
        d.update(
            t=float(msg.t),
            motors_stopped=msg.motors_stopped,
            reason=msg.reason,
            cmd_seq=msg.cmd_seq,
        )
    elif isinstance(msg, Ping):
        d.update(seq=msg.seq, t=float(msg.t))
    elif isinstance(msg, Pong):
        d.update(seq=msg.seq, t=float(msg.t), dropped=msg.dropped)
    elif isinstance(msg, Reset):
        d["seq"] = msg.seq
        if msg.state is not None:
            d["state"] = {"robot": _vec(msg.state.robot), "ball": _vec(msg.state.ball)}
        if msg.case is not None:
            c2 = msg.case
            d["case"] = {"seed": c2.seed, "count": c2.count, "index": c2.index}
    elif isinstance(msg, Error):
        d.update(
            code=msg.code, message=msg.message, versions=list(msg.versions), ref_seq=msg.ref_seq
        )
    return d


def pack(d: dict[str, Any]) -> bytes:
    """msgpack of a map, floats as float64, strings as str (no validation)."""
    return msgpack.packb(d, use_bin_type=True)


def encode(msg: Message, version: int = PROTOCOL_VERSION) -> bytes:
    """The bytes of ``msg``, checked by decoding them again.

    Raises ``ValueError`` if ``msg`` is not a valid message (a NaN, a number out of range, too
    big): this side never sends what the other side would drop.
    """
    data = pack(to_wire(msg, version))
    try:
        decode(data, version=version)
    except BadMessage as e:
        raise ValueError(f"refusing to send an invalid {_TYPE_OF[type(msg)]}: {e}") from None
    return data


# ----------------------------------------------------------------------------- decoding


def _no_ext(code: int, data: bytes) -> object:
    raise ValueError(f"msgpack ext type {code} is not used by the protocol")


def unpack(data: bytes) -> dict[str, Any]:
    """Bytes to a map with string keys, within the size limits; else :class:`BadMessage`."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise BadMessage("decode", f"not bytes but {type(data).__name__}")
    n = len(data)
    if n == 0:
        raise BadMessage("decode", "empty message")
    if n > MAX_MESSAGE_BYTES:
        raise BadMessage("size", f"{n} bytes, the limit is {MAX_MESSAGE_BYTES}")
    try:
        obj = msgpack.unpackb(
            bytes(data),
            raw=False,
            use_list=True,
            strict_map_key=True,
            max_str_len=MAX_STR,
            max_bin_len=MAX_STR,
            max_array_len=64,
            max_map_len=32,
            max_ext_len=0,
            ext_hook=_no_ext,
        )
    except msgpack.ExtraData:
        raise BadMessage("decode", "trailing bytes after the message") from None
    except Exception as e:  # noqa: BLE001 - any failure of the decoder is a bad message
        text = str(e) or type(e).__name__
        if "incomplete" in text.lower() or isinstance(e, msgpack.OutOfData):
            raise BadMessage("decode", "truncated msgpack") from None
        raise BadMessage("decode", f"not valid msgpack ({type(e).__name__}: {text[:80]})") from None
    if not isinstance(obj, dict):
        raise BadMessage("structure", f"top level is {_tname(obj)}, not a map")
    for k in obj:
        if not isinstance(k, str):
            raise BadMessage("structure", f"map key {k!r:.40} is not a string")
    return obj


def decode(
    data: bytes,
    *,
    accept: frozenset[str] | None = None,
    version: int = PROTOCOL_VERSION,
) -> Message:
    """The message in ``data``, or :class:`BadMessage`.

    ``accept`` limits the message types (:data:`CONTROLLER_ACCEPTS`, :data:`ROBOT_ACCEPTS`);
    ``version`` is the session's version, which every message but hello, welcome and error
    must carry.
    """
    d = unpack(data)
    return from_wire(d, accept=accept, version=version)


def from_wire(
    d: dict[str, Any], *, accept: frozenset[str] | None = None, version: int = PROTOCOL_VERSION
) -> Message:
    """Validate a decoded map and build its message; :class:`BadMessage` if invalid."""
    kind = d.get("type")
    if not isinstance(kind, str):
        raise BadMessage("field", "'type' missing or not a string")
    v = d.get("v")
    if not isinstance(v, int) or isinstance(v, bool):
        raise BadMessage("field", "'v' (protocol version) missing or not an integer")
    parser = _PARSERS.get(kind)
    if parser is None:
        raise BadMessage("type", f"unknown message type {kind!r:.40}")
    if kind not in ("hello", "welcome", "error") and v != version:
        raise BadMessage("version", f"{kind} of protocol version {v}, this link speaks {version}")
    if kind == "welcome" and v not in SUPPORTED_VERSIONS:
        raise BadMessage("version", f"welcome of unsupported protocol version {v}")
    if accept is not None and kind not in accept:
        raise BadMessage("unexpected", f"a {kind} is not expected from this peer")
    return parser(_Fields(d, kind))


def _tname(x: object) -> str:
    if x is None:
        return "nil"
    return {
        dict: "a map",
        list: "an array",
        str: "a string",
        bytes: "binary",
        bool: "a bool",
        int: "an integer",
        float: "a float",
    }.get(type(x), type(x).__name__)


class _Fields:
    """Typed, range-checked access to the fields of one message map."""

    __slots__ = ("d", "where")

    def __init__(self, d: dict[str, Any], where: str) -> None:
        self.d = d
        self.where = where

    def _get(self, key: str, required: bool) -> Any:
        if key not in self.d:
            if required:
                raise BadMessage("field", f"{self.where}: '{key}' is missing")
            return None
        return self.d[key]

    def integer(self, key: str, lo: int, hi: int, required: bool = True, default: int = 0) -> int:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, int) or isinstance(x, bool):
            raise BadMessage("field", f"{self.where}: '{key}' is {_tname(x)}, not an integer")
        if not lo <= x <= hi:
            raise BadMessage("range", f"{self.where}: '{key}' = {x} is outside [{lo}, {hi}]")
        return x

    def number(
        self, key: str, lo: float, hi: float, required: bool = True, default: float = 0.0
    ) -> float:
        x = self._get(key, required)
        if x is None and not required:
            return default
        return _number(x, f"{self.where}: '{key}'", lo, hi)

    def boolean(self, key: str, required: bool = True, default: bool = False) -> bool:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, bool):
            raise BadMessage("field", f"{self.where}: '{key}' is {_tname(x)}, not a bool")
        return x

    def string(
        self,
        key: str,
        choices: tuple[str, ...] | None = None,
        max_len: int = MAX_NAME,
        required: bool = True,
        default: str = "",
    ) -> str:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, str):
            raise BadMessage("field", f"{self.where}: '{key}' is {_tname(x)}, not a string")
        if len(x.encode()) > max_len:
            raise BadMessage("range", f"{self.where}: '{key}' is longer than {max_len} bytes")
        if choices is not None and x not in choices:
            raise BadMessage("range", f"{self.where}: '{key}' = {x!r:.40} is not one of {choices}")
        return x

    def vector(
        self, key: str, bounds: tuple[float, ...], nullable: bool, required: bool = True
    ) -> tuple[float, ...] | None:
        """An array of len(bounds) numbers, element i within +-bounds[i]; or nil if nullable."""
        x = self._get(key, required)
        if x is None:
            if nullable or not required:
                return None
            raise BadMessage("field", f"{self.where}: '{key}' is nil")
        if not isinstance(x, list):
            raise BadMessage("field", f"{self.where}: '{key}' is {_tname(x)}, not an array")
        if len(x) != len(bounds):
            raise BadMessage(
                "field", f"{self.where}: '{key}' has {len(x)} elements, not {len(bounds)}"
            )
        return tuple(
            _number(e, f"{self.where}: '{key}'[{i}]", -b, b)
            for i, (e, b) in enumerate(zip(x, bounds, strict=True))
        )

    def sub(self, key: str, required: bool = False) -> "_Fields | None":
        x = self._get(key, required)
        if x is None:
            return None
        if not isinstance(x, dict):
            raise BadMessage("field", f"{self.where}: '{key}' is {_tname(x)}, not a map")
        for k in x:
            if not isinstance(k, str):
                raise BadMessage("structure", f"{self.where}.{key}: a key is not a string")
        return _Fields(x, f"{self.where}.{key}")

    def int_list(self, key: str, lo: int, hi: int) -> tuple[int, ...]:
        x = self._get(key, True)
        if not isinstance(x, list) or not 1 <= len(x) <= MAX_LIST:
            raise BadMessage(
                "field", f"{self.where}: '{key}' must be an array of 1..{MAX_LIST} integers"
            )
        out = []
        for e in x:
            if not isinstance(e, int) or isinstance(e, bool) or not lo <= e <= hi:
                raise BadMessage(
                    "field", f"{self.where}: '{key}' holds {e!r:.20}, not an integer in range"
                )
            out.append(e)
        return tuple(out)

    def str_list(self, key: str, max_len: int = 32) -> tuple[str, ...]:
        x = self._get(key, True)
        if not isinstance(x, list) or len(x) > MAX_LIST:
            raise BadMessage("field", f"{self.where}: '{key}' must be an array of <= 16 strings")
        for e in x:
            if not isinstance(e, str) or len(e.encode()) > max_len:
                raise BadMessage("field", f"{self.where}: '{key}' holds a bad entry {e!r:.20}")
        return tuple(x)


def _number(x: object, what: str, lo: float, hi: float) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise BadMessage("field", f"{what} is {_tname(x)}, not a number")
    if isinstance(x, int):
        if not lo <= x <= hi:
            raise BadMessage("range", f"{what} = {x} is outside [{lo:g}, {hi:g}]")
        return float(x)
    if not math.isfinite(x):
        raise BadMessage("range", f"{what} is {x} (numbers must be finite)")
    if not lo <= x <= hi:
        raise BadMessage("range", f"{what} = {x:g} is outside [{lo:g}, {hi:g}]")
    return x


_POSE = (POS_MAX, POS_MAX, HEADING_MAX)
_ODO = (VEL_MAX, VEL_MAX, OMEGA_MAX_WIRE)
_XY = (POS_MAX, POS_MAX)
_ROBOT6 = (POS_MAX, POS_MAX, HEADING_MAX, VEL_MAX, VEL_MAX, OMEGA_MAX_WIRE)
_BALL4 = (POS_MAX, POS_MAX, VEL_MAX, VEL_MAX)


def _p_hello(f: _Fields) -> Hello:
    return Hello(
        versions=f.int_list("versions", 0, 65535),
        name=f.string("name"),
        truth=f.boolean("truth", required=False),
    )


def _p_welcome(f: _Fields) -> Welcome:
    sim = None
    s = f.sub("sim")
    if s is not None:
        sim = SimInfo(
            preset=s.string("preset"),
            v_max=s.number("v_max", 0.0, VEL_MAX),
            command_delay_cycles=s.integer("command_delay_cycles", 0, 1000),
            observation_delay_cycles=s.integer("observation_delay_cycles", 0, 1000),
            noisy=s.boolean("noisy"),
            max_time=s.number("max_time", 0.0, 1e6),
        )
    return Welcome(
        version=f.integer("v", 0, 65535),
        name=f.string("name"),
        kind=f.string("kind", KINDS),
        mode=f.string("mode", MODES),
        cycle_s=f.number("cycle_s", 1e-3, 1.0),
        watchdog_s=f.number("watchdog_s", 1e-3, 10.0),
        heartbeat_s=f.number("heartbeat_s", 1e-3, 10.0),
        max_bytes=f.integer("max_bytes", 256, TRANSPORT_MAX_BYTES),
        a_max=f.number("a_max", 0.0, ACC_MAX_WIRE),
        capabilities=f.str_list("capabilities"),
        sim=sim,
    )


def _p_frame(f: _Fields) -> Frame:
    pose = f.vector("robot_pose", _POSE, nullable=True)
    odo = f.vector("odometry", _ODO, nullable=False)
    ball = f.vector("ball", _XY, nullable=True)
    sensor = SensorFrame(
        seq=f.integer("seq", 0, SEQ_MAX),
        t=f.number("t", 0.0, T_MAX),
        robot_pose=pose,  # type: ignore[arg-type]
        odometry=odo,  # type: ignore[arg-type]
        ball=ball,  # type: ignore[arg-type]
        motors_stopped=f.boolean("motors_stopped"),
    )
    episode = None
    e = f.sub("episode")
    if e is not None:
        episode = EpisodeInfo(
            id=e.integer("id", 0, SEQ_MAX),
            cycle=e.integer("cycle", 0, SEQ_MAX),
            outcome=e.string("outcome", OUTCOMES),
            time=e.number("time", 0.0, T_MAX),
            reset_seq=e.integer("reset_seq", -1, SEQ_MAX),
        )
    truth = None
    tr = f.sub("truth")
    if tr is not None:
        truth = Truth(
            t=tr.number("t", 0.0, T_MAX),
            robot=tr.vector("robot", _ROBOT6, nullable=False),  # type: ignore[arg-type]
            ball=tr.vector("ball", _BALL4, nullable=False),  # type: ignore[arg-type]
        )
    return Frame(sensor, f.integer("cmd_seq", -1, SEQ_MAX), episode, truth)


def _p_cmd(f: _Fields) -> Command:
    face = f.vector("face", _XY, nullable=True)
    cmd = DriveCommand(
        ax=f.number("ax", -ACC_MAX_WIRE, ACC_MAX_WIRE),
        ay=f.number("ay", -ACC_MAX_WIRE, ACC_MAX_WIRE),
        brake=f.boolean("brake"),
        face=face,  # type: ignore[arg-type]
    )
    return Command(
        seq=f.integer("seq", 0, SEQ_MAX),
        cmd=cmd,
        frame_seq=f.integer("frame_seq", -1, SEQ_MAX),
        t=f.number("t", 0.0, T_MAX),
    )


def _p_status(f: _Fields) -> Status:
    return Status(
        t=f.number("t", 0.0, T_MAX),
        motors_stopped=f.boolean("motors_stopped"),
        reason=f.string("reason", STATUS_REASONS),
        cmd_seq=f.integer("cmd_seq", -1, SEQ_MAX),
    )


def _p_ping(f: _Fields) -> Ping:
    return Ping(seq=f.integer("seq", 0, SEQ_MAX), t=f.number("t", 0.0, T_MAX))


def _p_pong(f: _Fields) -> Pong:
    return Pong(
        seq=f.integer("seq", 0, SEQ_MAX),
        t=f.number("t", 0.0, T_MAX),
        dropped=f.integer("dropped", 0, SEQ_MAX),
    )


def _p_reset(f: _Fields) -> Reset:
    state = None
    s = f.sub("state")
    if s is not None:
        state = InitialState(
            robot=s.vector("robot", _ROBOT6, nullable=False),  # type: ignore[arg-type]
            ball=s.vector("ball", _BALL4, nullable=False),  # type: ignore[arg-type]
        )
    case = None
    c = f.sub("case")
    if c is not None:
        count = c.integer("count", 1, CASE_COUNT_MAX)
        index = c.integer("index", 0, count - 1)
        case = CaseRef(seed=c.integer("seed", 0, SEQ_MAX), count=count, index=index)
    if state is not None and case is not None:
        raise BadMessage("field", "reset: give 'state' or 'case', not both")
    return Reset(seq=f.integer("seq", 0, SEQ_MAX), state=state, case=case)


def _p_error(f: _Fields) -> Error:
    return Error(
        code=f.string("code", ERROR_CODES),
        message=f.string("message", max_len=MAX_STR),
        versions=f.int_list("versions", 0, 65535),
        ref_seq=f.integer("ref_seq", -1, SEQ_MAX),
    )


def _p_bye(f: _Fields) -> Bye:
    return Bye()


_PARSERS = {
    "hello": _p_hello,
    "welcome": _p_welcome,
    "frame": _p_frame,
    "cmd": _p_cmd,
    "status": _p_status,
    "ping": _p_ping,
    "pong": _p_pong,
    "reset": _p_reset,
    "error": _p_error,
    "bye": _p_bye,
}


def pick_version(offered: tuple[int, ...]) -> int | None:
    """The highest version in both ``offered`` and :data:`SUPPORTED_VERSIONS`, or None."""
    common = set(offered) & set(SUPPORTED_VERSIONS)
    return max(common) if common else None


# ----------------------------------------------------------------------------- dropping


class DropCounter:
    """Counts dropped messages by reason and logs each reason at most once a second.

    A log line names the side, the reason and what was wrong, and the running count, e.g.
    ``bridge: dropped a bad message from controller (range: cmd: 'ax' is nan (numbers must be
    finite)); 3 dropped so far``.
    """

    def __init__(self, side: str, logger: logging.Logger, interval: float = 1.0) -> None:
        self.side = side
        self.log = logger
        self.interval = interval
        self.total = 0
        self.by_reason: Counter[str] = Counter()
        self._last: dict[str, float] = {}
        self._quiet: Counter[str] = Counter()

    def drop(self, err: BadMessage, peer: str = "peer") -> None:
        self.total += 1
        self.by_reason[err.reason] += 1
        now = time.monotonic()
        last = self._last.get(err.reason)
        if last is not None and now - last < self.interval:
            self._quiet[err.reason] += 1
            return
        self._last[err.reason] = now
        more = self._quiet.pop(err.reason, 0)
        extra = f" (+{more} more of this kind since the last line)" if more else ""
        self.log.warning(
            "%s: dropped a bad message from %s (%s: %s); %d dropped so far%s",
            self.side,
            peer,
            err.reason,
            err.detail,
            self.total,
            extra,
        )

    def as_dict(self) -> dict[str, int]:
        return {"total": self.total, **dict(self.by_reason)}
