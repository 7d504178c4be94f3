"""Bytes to messages: unpacking within the size limits, then each message type's parser.

:func:`decode` raises :class:`BadMessage` for anything that is not exactly a valid message and
nothing else, whatever the input.
"""

import math
from typing import Any

import msgpack

from drivers.protocol.fields import Fields, type_name
from drivers.protocol.hot import HOT
from drivers.protocol.layout import decode_fixed
from drivers.protocol.messages import (
    ACC_MAX_WIRE,
    CASE_COUNT_MAX,
    ERROR_CODES,
    HEADING_MAX,
    KINDS,
    MAX_MESSAGE_BYTES,
    MAX_STR,
    MODES,
    OMEGA_MAX_WIRE,
    OUTCOMES,
    POS_MAX,
    PROTOCOL_VERSION,
    RESET_POS_MAX,
    RESET_SPEED_MAX,
    SEQ_MAX,
    STATUS_REASONS,
    SUPPORTED_VERSIONS,
    T_MAX,
    TRANSPORT_MAX_BYTES,
    TYPE_NAMES,
    VEL_MAX,
    BadMessage,
    Bye,
    CaseRef,
    Command,
    EpisodeInfo,
    Error,
    Frame,
    Hello,
    InitialState,
    Message,
    Ping,
    Pong,
    Reset,
    SimInfo,
    Status,
    Truth,
    Welcome,
)
from tribots.core.types import DriveCommand, SensorFrame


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
        raise BadMessage("structure", f"top level is {type_name(obj)}, not a map")
    for k in obj:
        if type(k) is not str:  # str or bytes (a bin key) is all msgpack gives here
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
    must carry. A frame or command in its fixed layout (:mod:`drivers.protocol.layout`, what
    this package writes) is read with one struct call; anything else is unpacked and parsed.
    """
    if type(data) is bytes:
        msg = decode_fixed(data, version)
        if msg is not None and (accept is None or TYPE_NAMES[type(msg)] in accept):
            return msg
    d = unpack(data)
    return from_wire(d, accept=accept, version=version)


def from_wire(
    d: dict[str, Any], *, accept: frozenset[str] | None = None, version: int = PROTOCOL_VERSION
) -> Message:
    """Validate a decoded map and build its message; :class:`BadMessage` if invalid.

    The messages of every cycle go down :mod:`drivers.protocol.hot` first; anything it does
    not take comes here to the general parser, which accepts it or says exactly what is wrong.
    """
    kind = d.get("type")
    hot = HOT.get(kind) if type(kind) is str else None
    if hot is not None:
        v = d.get("v")
        if type(v) is int and v == version and (accept is None or kind in accept):
            msg = hot(d)
            if msg is not None:
                return msg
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
    return parser(Fields(d, kind))


_POSE = (POS_MAX, POS_MAX, HEADING_MAX)
_ODO = (VEL_MAX, VEL_MAX, OMEGA_MAX_WIRE)
_XY = (POS_MAX, POS_MAX)
_ROBOT6 = (POS_MAX, POS_MAX, HEADING_MAX, VEL_MAX, VEL_MAX, OMEGA_MAX_WIRE)
_BALL4 = (POS_MAX, POS_MAX, VEL_MAX, VEL_MAX)
_RESET_ROBOT6 = (RESET_POS_MAX, RESET_POS_MAX, HEADING_MAX, RESET_SPEED_MAX, RESET_SPEED_MAX,
                 OMEGA_MAX_WIRE)  # fmt: skip
_RESET_BALL4 = (RESET_POS_MAX, RESET_POS_MAX, RESET_SPEED_MAX, RESET_SPEED_MAX)


def _p_hello(f: Fields) -> Hello:
    return Hello(
        versions=f.int_list("versions", 0, 65535),
        name=f.string("name"),
        truth=f.boolean("truth", required=False),
    )


def _p_welcome(f: Fields) -> Welcome:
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


def _p_frame(f: Fields) -> Frame:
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


def _p_cmd(f: Fields) -> Command:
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


def _p_status(f: Fields) -> Status:
    return Status(
        t=f.number("t", 0.0, T_MAX),
        motors_stopped=f.boolean("motors_stopped"),
        reason=f.string("reason", STATUS_REASONS),
        cmd_seq=f.integer("cmd_seq", -1, SEQ_MAX),
    )


def _p_ping(f: Fields) -> Ping:
    return Ping(seq=f.integer("seq", 0, SEQ_MAX), t=f.number("t", 0.0, T_MAX))


def _p_pong(f: Fields) -> Pong:
    return Pong(
        seq=f.integer("seq", 0, SEQ_MAX),
        t=f.number("t", 0.0, T_MAX),
        dropped=f.integer("dropped", 0, SEQ_MAX),
    )


def _p_reset(f: Fields) -> Reset:
    state = None
    s = f.sub("state")
    if s is not None:
        robot = s.vector("robot", _RESET_ROBOT6, nullable=False)
        ball = s.vector("ball", _RESET_BALL4, nullable=False)
        for what, v in (("robot", robot[3:5]), ("ball", ball[2:4])):  # type: ignore[index]
            if math.hypot(*v) > RESET_SPEED_MAX:
                raise BadMessage(
                    "range", f"reset: {what} speed {math.hypot(*v):.3g} m/s > {RESET_SPEED_MAX}"
                )
        state = InitialState(robot=robot, ball=ball)  # type: ignore[arg-type]
    case = None
    c = f.sub("case")
    if c is not None:
        count = c.integer("count", 1, CASE_COUNT_MAX)
        index = c.integer("index", 0, count - 1)
        case = CaseRef(seed=c.integer("seed", 0, SEQ_MAX), count=count, index=index)
    return Reset(seq=f.integer("seq", 0, SEQ_MAX), state=state, case=case)


def _p_error(f: Fields) -> Error:
    return Error(
        code=f.string("code", ERROR_CODES),
        message=f.string("message", max_len=MAX_STR),
        versions=f.int_list("versions", 0, 65535),
        ref_seq=f.integer("ref_seq", -1, SEQ_MAX),
    )


def _p_bye(f: Fields) -> Bye:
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
