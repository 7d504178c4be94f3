"""Messages to bytes: the wire map of each message, checked before it is packed.

Frames and commands, the messages of every cycle, are written in their fixed layouts
(:mod:`drivers.protocol.layout`: every number in a slot of fixed width, checked slot by slot
and packed by one struct call, :func:`encode_frame`, :func:`encode_cmd`); a field that does not
fit a layout sends them down the path of every other message, which refuses it saying why.

The map is correct by construction in its shape (the keys, the nesting, numbers written as
floats, flags as bools); what a message's values could still get wrong (a NaN, a number out
of range, a name too long) is checked on the map by the same rules the receiving side
applies (:func:`~drivers.protocol.decode.from_wire`, the messages of every cycle through
:mod:`drivers.protocol.hot`), and the packed size against the limit. The bytes are not
decoded again: ``tests/test_protocol_hot.py`` checks that what is encoded decodes to the same
message, for every kind and at the bounds.
"""

import threading
from typing import Any

import msgpack

from drivers.protocol.decode import from_wire
from drivers.protocol.hot import HOT
from drivers.protocol.layout import cmd_bytes, frame_bytes
from drivers.protocol.messages import (
    MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION,
    TYPE_NAMES,
    BadMessage,
    Command,
    EpisodeInfo,
    Error,
    Frame,
    Hello,
    Message,
    Ping,
    Pong,
    Reset,
    Status,
    Truth,
    Welcome,
)
from tribots.core.types import DriveCommand


def _vec(v: tuple[float, ...] | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def frame_wire(
    seq: int,
    t: float,
    robot_pose: tuple[float, ...] | None,
    odometry: tuple[float, ...],
    ball: tuple[float, ...] | None,
    motors_stopped: bool,
    cmd_seq: int,
    episode: EpisodeInfo | None = None,
    truth: Truth | None = None,
    version: int = PROTOCOL_VERSION,
) -> dict[str, Any]:
    """The wire map of a frame from its fields: what the bridge sends every cycle, without
    building the :class:`SensorFrame` and :class:`Frame` only to take them apart again."""
    d: dict[str, Any] = {
        "type": "frame",
        "v": version,
        "seq": seq,
        "t": float(t),
        "robot_pose": _vec(robot_pose),  # any length: the check refuses a wrong one
        "odometry": _vec(odometry),
        "ball": _vec(ball),
        "motors_stopped": bool(motors_stopped),
        "cmd_seq": cmd_seq,
    }
    if episode is not None:
        e = episode
        d["episode"] = {
            "id": e.id,
            "cycle": e.cycle,
            "outcome": e.outcome,
            "time": float(e.time),
            "reset_seq": e.reset_seq,
        }
    if truth is not None:
        d["truth"] = {"t": float(truth.t), "robot": _vec(truth.robot), "ball": _vec(truth.ball)}
    return d


def _wire_frame(msg: Frame, version: int) -> dict[str, Any]:
    f = msg.sensor
    return frame_wire(
        f.seq, f.t, f.robot_pose, f.odometry, f.ball, f.motors_stopped, msg.cmd_seq,
        msg.episode, msg.truth, version,
    )  # fmt: skip


def cmd_wire(
    seq: int, cmd: DriveCommand, frame_seq: int, t: float, version: int = PROTOCOL_VERSION
) -> dict[str, Any]:
    """The wire map of a command from its fields (the controller's every cycle, without the
    :class:`Command`)."""
    return {
        "type": "cmd",
        "v": version,
        "seq": seq,
        "t": float(t),
        "frame_seq": frame_seq,
        "ax": float(cmd.ax),
        "ay": float(cmd.ay),
        "brake": bool(cmd.brake),
        "face": _vec(cmd.face),
    }


def _wire_cmd(msg: Command, version: int) -> dict[str, Any]:
    return cmd_wire(msg.seq, msg.cmd, msg.frame_seq, msg.t, version)


_WIRE_HOT = {Frame: _wire_frame, Command: _wire_cmd}
"""The maps of the messages of every cycle, written out as literals (the keys in the order
the protocol's example bytes show, ``docs/protocol.md``)."""


def to_wire(msg: Message, version: int = PROTOCOL_VERSION) -> dict[str, Any]:
    """The msgpack map of ``msg``."""
    hot = _WIRE_HOT.get(type(msg))
    if hot is not None:
        return hot(msg, version)  # type: ignore[arg-type]
    kind = TYPE_NAMES[type(msg)]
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


def checked_wire(msg: Message, version: int = PROTOCOL_VERSION) -> dict[str, Any]:
    """The msgpack map of ``msg``, valid for the other side; else ``ValueError`` saying why."""
    return check_wire(to_wire(msg, version), version)


def check_wire(d: dict[str, Any], version: int = PROTOCOL_VERSION) -> dict[str, Any]:
    """``d`` (a map :func:`to_wire`, :func:`frame_wire` or :func:`cmd_wire` made) if it is
    valid for the other side; else ``ValueError`` saying why."""
    hot = HOT.get(d["type"])
    if hot is not None and d["v"] == version and hot(d, False):
        return d  # valid: the fast path's check, no message built
    try:
        from_wire(d, version=version)
    except BadMessage as e:
        raise ValueError(f"refusing to send an invalid {d['type']}: {e}") from None
    return d


_packers = threading.local()
"""Each thread's packer, kept: ``packb`` builds one (and its buffer) per call, a third of the
packing of a frame. A packer resets itself after each message, and after a failed one."""


def _packer() -> msgpack.Packer:
    try:
        return _packers.packer
    except AttributeError:
        _packers.packer = p = msgpack.Packer(use_bin_type=True)
        return p


def pack_checked(d: dict[str, Any], kind: str = "message") -> bytes:
    """:func:`pack` of a map :func:`checked_wire` made, refused if above the size limit."""
    data = _packer().pack(d)
    if len(data) > MAX_MESSAGE_BYTES:
        raise ValueError(
            f"refusing to send an invalid {kind}: size: {len(data)} bytes, "
            f"the limit is {MAX_MESSAGE_BYTES}"
        )
    return data


def encode_frame(
    seq: int,
    t: float,
    robot_pose: tuple[float, ...] | None,
    odometry: tuple[float, ...],
    ball: tuple[float, ...] | None,
    motors_stopped: bool,
    cmd_seq: int,
    episode: EpisodeInfo | None = None,
    truth: Truth | None = None,
    version: int = PROTOCOL_VERSION,
) -> bytes:
    """The bytes of a frame from its fields (the bridge's every cycle); ``ValueError`` if the
    other side would drop it."""
    data = frame_bytes(
        seq, t, robot_pose, odometry, ball, motors_stopped, cmd_seq, episode, truth, version
    )
    if data is not None:
        return data
    d = frame_wire(
        seq, t, robot_pose, odometry, ball, motors_stopped, cmd_seq, episode, truth, version
    )
    return pack_checked(check_wire(d, version), "frame")


def encode_cmd(
    seq: int, cmd: DriveCommand, frame_seq: int, t: float, version: int = PROTOCOL_VERSION
) -> bytes:
    """The bytes of a command from its fields (the controller's every cycle); ``ValueError``
    if the other side would drop it."""
    data = cmd_bytes(seq, cmd, frame_seq, t, version)
    if data is not None:
        return data
    return pack_checked(check_wire(cmd_wire(seq, cmd, frame_seq, t, version), version), "cmd")


def encode(msg: Message, version: int = PROTOCOL_VERSION) -> bytes:
    """The bytes of ``msg``.

    Raises ``ValueError`` if ``msg`` is not a valid message (a NaN, a number out of range, too
    big): this side never sends what the other side would drop.
    """
    if type(msg) is Frame:
        f = msg.sensor
        return encode_frame(
            f.seq, f.t, f.robot_pose, f.odometry, f.ball, f.motors_stopped, msg.cmd_seq,
            msg.episode, msg.truth, version,
        )  # fmt: skip
    if type(msg) is Command:
        return encode_cmd(msg.seq, msg.cmd, msg.frame_seq, msg.t, version)
    return pack_checked(checked_wire(msg, version), TYPE_NAMES[type(msg)])
