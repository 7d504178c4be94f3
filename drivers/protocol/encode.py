"""Messages to bytes: the wire map of each message, checked before it is packed.

The map is correct by construction in its shape (the keys, the nesting, numbers written as
floats, flags as bools); what a message's values could still get wrong (a NaN, a number out
of range, a name too long) is checked on the map by the same rules the receiving side
applies (:func:`~drivers.protocol.decode.from_wire`, the messages of every cycle through
:mod:`drivers.protocol.hot`), and the packed size against the limit. The bytes are not
decoded again: ``tests/test_protocol_hot.py`` checks that what is encoded decodes to the same
message, for every kind and at the bounds.
"""

from typing import Any

import msgpack

from drivers.protocol.decode import from_wire
from drivers.protocol.hot import HOT
from drivers.protocol.messages import (
    MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION,
    TYPE_NAMES,
    BadMessage,
    Command,
    Error,
    Frame,
    Hello,
    Message,
    Ping,
    Pong,
    Reset,
    Status,
    Welcome,
)


def _vec(v: tuple[float, ...] | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def _wire_frame(msg: Frame, version: int) -> dict[str, Any]:
    f = msg.sensor
    p, o, b = f.robot_pose, f.odometry, f.ball  # any length: the check refuses a wrong one
    d: dict[str, Any] = {
        "type": "frame",
        "v": version,
        "seq": f.seq,
        "t": float(f.t),
        "robot_pose": _vec(p),
        "odometry": _vec(o),
        "ball": _vec(b),
        "motors_stopped": bool(f.motors_stopped),
        "cmd_seq": msg.cmd_seq,
    }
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
    return d


def _wire_cmd(msg: Command, version: int) -> dict[str, Any]:
    c = msg.cmd
    return {
        "type": "cmd",
        "v": version,
        "seq": msg.seq,
        "t": float(msg.t),
        "frame_seq": msg.frame_seq,
        "ax": float(c.ax),
        "ay": float(c.ay),
        "brake": bool(c.brake),
        "face": _vec(c.face),
    }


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
    d = to_wire(msg, version)
    hot = HOT.get(d["type"])
    if hot is not None and d["v"] == version and hot(d, False):
        return d  # valid: the fast path's check, no message built
    try:
        from_wire(d, version=version)
    except BadMessage as e:
        raise ValueError(f"refusing to send an invalid {TYPE_NAMES[type(msg)]}: {e}") from None
    return d


def pack_checked(d: dict[str, Any], kind: str = "message") -> bytes:
    """:func:`pack` of a map :func:`checked_wire` made, refused if above the size limit."""
    data = msgpack.packb(d, use_bin_type=True)
    if len(data) > MAX_MESSAGE_BYTES:
        raise ValueError(
            f"refusing to send an invalid {kind}: size: {len(data)} bytes, "
            f"the limit is {MAX_MESSAGE_BYTES}"
        )
    return data


def encode(msg: Message, version: int = PROTOCOL_VERSION) -> bytes:
    """The bytes of ``msg``.

    Raises ``ValueError`` if ``msg`` is not a valid message (a NaN, a number out of range, too
    big): this side never sends what the other side would drop.
    """
    return pack_checked(checked_wire(msg, version), TYPE_NAMES[type(msg)])
