"""The fast path of validation, for the messages of every cycle: frame, cmd, ping, pong, status.

Each function here takes a decoded wire map and returns its message when every field is of
the exact type the encoder writes (``type(x) is float``, a list of floats, ``True``/``False``)
and within its range, else None; nothing is raised. With ``build=False`` it only checks (the
encoder's check of the map it is about to send): True for a valid map, None otherwise. A None
sends the map down the general parser (:mod:`drivers.protocol.decode`'s ``_p_*`` on
:class:`~drivers.protocol.fields.Fields`), which accepts what the fast path would not take
(an integer where a number goes) or raises the exact
:class:`~drivers.protocol.messages.BadMessage`. So the fast path never widens what is
accepted: what it returns, the general parser returns too (``tests/test_protocol_hot.py``
checks the two agree), and a bad message costs no more than before.

One straight pass of dictionary look-ups and comparisons per message, no exceptions, no
per-field calls: the general parser spent most of the link's own time on the round trip.
"""

from typing import Any

from drivers.protocol.messages import (
    ACC_MAX_WIRE,
    HEADING_MAX,
    OMEGA_MAX_WIRE,
    OUTCOMES,
    POS_MAX,
    SEQ_MAX,
    STATUS_REASONS,
    T_MAX,
    VEL_MAX,
    Command,
    EpisodeInfo,
    Frame,
    Ping,
    Pong,
    Status,
    Truth,
)
from tribots.core.records import maker
from tribots.core.types import DriveCommand, SensorFrame

_frame, _sensor, _episode = maker(Frame), maker(SensorFrame), maker(EpisodeInfo)
_command, _drive = maker(Command), maker(DriveCommand)

_ABSENT = object()
"""A key that is not there (``face`` and the vectors must be present, nil or not)."""

# Written out in line, field by field: a call costs more here than the checks it would hold.
# A float that is NaN fails every comparison, so a range test refuses it too.
_P, _H, _V, _W = POS_MAX, HEADING_MAX, VEL_MAX, OMEGA_MAX_WIRE
_A, _S, _T = ACC_MAX_WIRE, SEQ_MAX, T_MAX


def _str_keys(m: dict) -> bool:
    for k in m:
        if type(k) is not str:
            return False
    return True


def frame(d: dict[str, Any], build: bool = True) -> Frame | bool | None:
    seq, t, cs, stopped = d.get("seq"), d.get("t"), d.get("cmd_seq"), d.get("motors_stopped")
    o = d.get("odometry")
    if not (
        type(seq) is int and 0 <= seq <= _S
        and type(t) is float and 0.0 <= t <= _T
        and type(cs) is int and -1 <= cs <= _S
        and (stopped is True or stopped is False)
        and type(o) is list and len(o) == 3
        and type(o[0]) is float and -_V <= o[0] <= _V
        and type(o[1]) is float and -_V <= o[1] <= _V
        and type(o[2]) is float and -_W <= o[2] <= _W
    ):  # fmt: skip
        return None
    pose = d.get("robot_pose", _ABSENT)
    if pose is not None:
        if not (
            type(pose) is list and len(pose) == 3
            and type(pose[0]) is float and -_P <= pose[0] <= _P
            and type(pose[1]) is float and -_P <= pose[1] <= _P
            and type(pose[2]) is float and -_H <= pose[2] <= _H
        ):  # fmt: skip
            return None
        pose = tuple(pose)
    ball = d.get("ball", _ABSENT)
    if ball is not None:
        if not (
            type(ball) is list and len(ball) == 2
            and type(ball[0]) is float and -_P <= ball[0] <= _P
            and type(ball[1]) is float and -_P <= ball[1] <= _P
        ):  # fmt: skip
            return None
        ball = tuple(ball)
    episode = None
    e = d.get("episode")
    if e is not None:
        if type(e) is not dict or not _str_keys(e):
            return None
        eid, cyc, out, et, rs = (
            e.get("id"), e.get("cycle"), e.get("outcome"), e.get("time"), e.get("reset_seq")
        )  # fmt: skip
        if not (
            type(eid) is int and 0 <= eid <= _S
            and type(cyc) is int and 0 <= cyc <= _S
            and type(out) is str and out in OUTCOMES
            and type(et) is float and 0.0 <= et <= _T
            and type(rs) is int and -1 <= rs <= _S
        ):  # fmt: skip
            return None
        if build:
            episode = _episode(eid, cyc, out, et, rs)
    truth = None
    tr = d.get("truth")
    if tr is not None:
        if type(tr) is not dict or not _str_keys(tr):
            return None
        tt, r, b = tr.get("t"), tr.get("robot"), tr.get("ball")
        if not (
            type(tt) is float and 0.0 <= tt <= _T
            and type(r) is list and len(r) == 6
            and type(r[0]) is float and -_P <= r[0] <= _P
            and type(r[1]) is float and -_P <= r[1] <= _P
            and type(r[2]) is float and -_H <= r[2] <= _H
            and type(r[3]) is float and -_V <= r[3] <= _V
            and type(r[4]) is float and -_V <= r[4] <= _V
            and type(r[5]) is float and -_W <= r[5] <= _W
            and type(b) is list and len(b) == 4
            and type(b[0]) is float and -_P <= b[0] <= _P
            and type(b[1]) is float and -_P <= b[1] <= _P
            and type(b[2]) is float and -_V <= b[2] <= _V
            and type(b[3]) is float and -_V <= b[3] <= _V
        ):  # fmt: skip
            return None
        if build:
            truth = Truth(tt, tuple(r), tuple(b))  # type: ignore[arg-type]
    if not build:
        return True
    return _frame(_sensor(seq, t, pose, tuple(o), ball, stopped), cs, episode, truth)


def cmd(d: dict[str, Any], build: bool = True) -> Command | bool | None:
    seq, t, fs = d.get("seq"), d.get("t"), d.get("frame_seq")
    ax, ay, brake = d.get("ax"), d.get("ay"), d.get("brake")
    if not (
        type(seq) is int and 0 <= seq <= _S
        and type(t) is float and 0.0 <= t <= _T
        and type(fs) is int and -1 <= fs <= _S
        and type(ax) is float and -_A <= ax <= _A
        and type(ay) is float and -_A <= ay <= _A
        and (brake is True or brake is False)
    ):  # fmt: skip
        return None
    face = d.get("face", _ABSENT)
    if face is not None:
        if not (
            type(face) is list and len(face) == 2
            and type(face[0]) is float and -_P <= face[0] <= _P
            and type(face[1]) is float and -_P <= face[1] <= _P
        ):  # fmt: skip
            return None
        face = tuple(face)
    if not build:
        return True
    return _command(seq, _drive(ax, ay, brake, face), fs, t)


def ping(d: dict[str, Any], build: bool = True) -> Ping | bool | None:
    seq, t = d.get("seq"), d.get("t")
    if type(seq) is int and 0 <= seq <= _S and type(t) is float and 0.0 <= t <= _T:
        return Ping(seq, t) if build else True
    return None


def pong(d: dict[str, Any], build: bool = True) -> Pong | bool | None:
    seq, t, n = d.get("seq"), d.get("t"), d.get("dropped")
    if (
        type(seq) is int and 0 <= seq <= _S
        and type(t) is float and 0.0 <= t <= _T
        and type(n) is int and 0 <= n <= _S
    ):  # fmt: skip
        return Pong(seq, t, n) if build else True
    return None


def status(d: dict[str, Any], build: bool = True) -> Status | bool | None:
    t, stopped, reason, cs = d.get("t"), d.get("motors_stopped"), d.get("reason"), d.get("cmd_seq")
    if (
        type(t) is float and 0.0 <= t <= _T
        and (stopped is True or stopped is False)
        and type(reason) is str and reason in STATUS_REASONS
        and type(cs) is int and -1 <= cs <= _S
    ):  # fmt: skip
        return Status(t, stopped, reason, cs) if build else True
    return None


HOT = {"frame": frame, "cmd": cmd, "ping": ping, "pong": pong, "status": status}
"""The fast path of each message type that has one (all of them need the session's version)."""
