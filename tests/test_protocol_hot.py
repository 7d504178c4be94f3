"""The fast path of validation (drivers/protocol/hot.py) and the encoder that no longer decodes
its own bytes: both as strict as the general parser, never more lenient.

- every message kind round-trips, at the bounds of each range and with every nullable field
  nil; a value just outside a bound is refused by the encoder as the receiver would drop it;
- on valid maps, single-field mutations and random maps of real field names, the fast path
  returns exactly what the general parser returns, or leaves the map to it (None); its check
  (``build=False``) says valid exactly when it would build a message;
- the encoder refuses exactly what the general parser refuses, and neither the driver nor the
  bridge decodes a message it sends.
"""

import importlib
import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers import protocol as P
from drivers.protocol.hot import HOT
from tribots.core.types import DriveCommand, SensorFrame

decode_module = importlib.import_module("drivers.protocol.decode")
"""The module (``P.decode`` is its function of that name)."""


def general(d: dict, **kw) -> P.Message:
    """What the general parser alone makes of ``d`` (the fast path switched off)."""
    saved = decode_module.HOT
    decode_module.HOT = {}
    try:
        return P.from_wire(d, **kw)
    finally:
        decode_module.HOT = saved


def general_outcome(d: dict) -> object:
    try:
        return general(d)
    except P.BadMessage as e:
        return ("bad", e.reason)


def _out(x: float) -> float:
    return math.nextafter(x, math.inf)


def bound_frames() -> list[P.Frame]:
    """Frames at every bound of every range, and with each nullable part nil."""
    P_, H, V, W = P.POS_MAX, P.HEADING_MAX, P.VEL_MAX, P.OMEGA_MAX_WIRE
    out = []
    for s in (1.0, -1.0):
        out.append(
            P.Frame(
                SensorFrame(
                    P.SEQ_MAX,
                    P.T_MAX,
                    (s * P_, -s * P_, s * H),
                    (s * V, -s * V, s * W),
                    (s * P_, s * P_),
                    True,
                ),  # fmt: skip
                cmd_seq=P.SEQ_MAX if s > 0 else -1,
                episode=P.EpisodeInfo(P.SEQ_MAX, P.SEQ_MAX, "timeout", P.T_MAX, P.SEQ_MAX),
                truth=P.Truth(
                    P.T_MAX,
                    (s * P_, s * P_, s * H, s * V, s * V, s * W),
                    (s * P_, -s * P_, s * V, -s * V),
                ),  # fmt: skip
            )
        )
    out.append(P.Frame(SensorFrame(0, 0.0, None, (0.0, -0.0, 0.0), None, False), -1))
    for outcome in P.OUTCOMES:
        ep = P.EpisodeInfo(0, 0, outcome, 0.0, -1)
        out.append(P.Frame(SensorFrame(0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None), 0, ep))
    return out


def bound_commands() -> list[P.Command]:
    A, P_ = P.ACC_MAX_WIRE, P.POS_MAX
    return [
        P.Command(P.SEQ_MAX, DriveCommand(A, -A, True, (P_, -P_)), P.SEQ_MAX, P.T_MAX),
        P.Command(0, DriveCommand(-A, A, False, (-P_, P_)), -1, 0.0),
        P.Command(1, DriveCommand(0.0, 0.0, False, None), 0, 0.0),
    ]


BOUNDS = [
    *bound_frames(),
    *bound_commands(),
    *(P.Status(t, s, r, c) for t, s, r, c in
      [(0.0, True, r, -1) for r in P.STATUS_REASONS] + [(P.T_MAX, False, "command", P.SEQ_MAX)]),
    P.Ping(0, 0.0), P.Ping(P.SEQ_MAX, P.T_MAX),
    P.Pong(0, 0.0, 0), P.Pong(P.SEQ_MAX, P.T_MAX, P.SEQ_MAX),
    P.Hello((0, 65535), "x" * P.MAX_NAME, True),
    P.Welcome(1, "b" * P.MAX_NAME, "sim", "lockstep", 1e-3, 10.0, 1e-3, P.TRANSPORT_MAX_BYTES,
              P.ACC_MAX_WIRE, tuple("c" * 32 for _ in range(P.MAX_LIST)),
              P.SimInfo("p", P.VEL_MAX, 1000, 0, False, 1e6)),
    P.Reset(P.SEQ_MAX, state=P.InitialState(
        (P.RESET_POS_MAX, -P.RESET_POS_MAX, P.HEADING_MAX, 3.0, 4.0, P.OMEGA_MAX_WIRE),
        (-P.RESET_POS_MAX, P.RESET_POS_MAX, 0.0, -P.RESET_SPEED_MAX))),
    P.Reset(0, case=P.CaseRef(P.SEQ_MAX, P.CASE_COUNT_MAX, P.CASE_COUNT_MAX - 1)),
    P.Error("bad_reset", "m" * P.MAX_STR, (1,) * P.MAX_LIST, P.SEQ_MAX),
    P.Bye(),
]  # fmt: skip


@pytest.mark.parametrize("msg", BOUNDS, ids=lambda m: type(m).__name__)
def test_every_kind_round_trips_at_its_bounds(msg):
    data = P.encode(msg)
    assert len(data) <= P.MAX_MESSAGE_BYTES
    assert P.decode(data) == msg
    d = P.unpack(data)
    assert general(d) == msg  # the general parser agrees
    hot = HOT.get(d["type"])
    if hot is not None:
        assert hot(d) == msg and hot(d, False) is True  # taken by the fast path


def _beyond(frame: P.Frame, where: str) -> P.Frame:
    s = frame.sensor
    if where == "pose":
        return P.Frame(SensorFrame(s.seq, s.t, (_out(P.POS_MAX), 0.0, 0.0), s.odometry, None))
    if where == "heading":
        return P.Frame(SensorFrame(s.seq, s.t, (0.0, 0.0, _out(P.HEADING_MAX)), s.odometry, None))
    if where == "odometry":
        return P.Frame(SensorFrame(s.seq, s.t, None, (0.0, 0.0, _out(P.OMEGA_MAX_WIRE)), None))
    if where == "ball":
        return P.Frame(SensorFrame(s.seq, s.t, None, s.odometry, (0.0, -_out(P.POS_MAX))))
    if where == "t":
        return P.Frame(SensorFrame(s.seq, _out(P.T_MAX), None, s.odometry, None))
    if where == "seq":
        return P.Frame(SensorFrame(P.SEQ_MAX + 1, s.t, None, s.odometry, None))
    if where == "cmd_seq":
        return P.Frame(s, -2)
    if where == "episode":
        return P.Frame(s, 0, P.EpisodeInfo(0, 0, "running", -0.1, -1))
    if where == "outcome":
        return P.Frame(s, 0, P.EpisodeInfo(0, 0, "won", 0.0, -1))
    if where == "truth":
        return P.Frame(s, 0, None, P.Truth(0.0, (0.0,) * 5 + (math.inf,), (0.0,) * 4))
    if where == "short":
        return P.Frame(SensorFrame(s.seq, s.t, (0.0, 0.0), s.odometry, None))
    if where == "long":
        return P.Frame(SensorFrame(s.seq, s.t, None, (0.0, 0.0, 0.0, 0.0), None))
    raise AssertionError(where)


@pytest.mark.parametrize(
    "where",
    ["pose", "heading", "odometry", "ball", "t", "seq", "cmd_seq", "episode", "outcome", "truth",
     "short", "long"],
)  # fmt: skip
def test_just_outside_a_bound_the_encoder_refuses_a_frame(where):
    base = bound_frames()[2]
    bad = _beyond(base, where)
    with pytest.raises(ValueError, match="refusing to send an invalid frame"):
        P.encode(bad)
    d = P.to_wire(bad)
    assert HOT["frame"](d) is None and HOT["frame"](d, False) is None
    with pytest.raises(P.BadMessage):
        general(d)


@pytest.mark.parametrize(
    "cmd",
    [
        DriveCommand(_out(P.ACC_MAX_WIRE), 0.0),
        DriveCommand(0.0, -_out(P.ACC_MAX_WIRE)),
        DriveCommand(math.nan, 0.0),
        DriveCommand(0.0, math.inf),
        DriveCommand(0.0, 0.0, face=(_out(P.POS_MAX), 0.0)),
        DriveCommand(0.0, 0.0, face=(0.0, math.nan)),
        DriveCommand(0.0, 0.0, face=(0.0, 0.0, 0.0)),  # type: ignore[arg-type]
    ],
)
def test_just_outside_a_bound_the_encoder_refuses_a_command(cmd):
    with pytest.raises(ValueError, match="refusing to send an invalid cmd"):
        P.encode(P.Command(1, cmd, 0, 0.0))
    with pytest.raises(ValueError):
        P.encode(P.Command(-1, DriveCommand(0.0, 0.0), 0, 0.0))


# ------------------------------------------------------------------ the two parsers agree

values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([P.POS_MAX, -P.POS_MAX, P.SEQ_MAX, P.SEQ_MAX + 1, -1, 0, "running"])
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=7) | st.dictionaries(st.text(max_size=10), inner,
                                                                max_size=6),
    max_leaves=16,
)  # fmt: skip
EDGES = sorted(
    {x * s for x in (P.POS_MAX, P.HEADING_MAX, P.VEL_MAX, P.OMEGA_MAX_WIRE, P.ACC_MAX_WIRE,
                     P.RESET_SPEED_MAX, 1.0) for s in (1.0, -1.0)}
    | {math.nextafter(x * s, math.inf * s) for x in (P.POS_MAX, P.HEADING_MAX, P.VEL_MAX,
       P.OMEGA_MAX_WIRE, P.ACC_MAX_WIRE) for s in (1.0, -1.0)}
)  # fmt: skip
"""Each bound of a vector's elements, and the float just beyond it."""
vectors = st.lists(
    st.sampled_from(EDGES) | st.floats(allow_nan=True, allow_infinity=True) | st.integers(-3, 3),
    min_size=1,
    max_size=7,
)
"""Arrays of numbers at and beyond the bounds: where a lenient check would show."""
HOT_FIELDS = {
    "frame": ["seq", "t", "robot_pose", "odometry", "ball", "motors_stopped", "cmd_seq",
              "episode", "truth", "type", "v"],
    "cmd": ["seq", "t", "frame_seq", "ax", "ay", "brake", "face", "type", "v"],
    "ping": ["seq", "t", "v"],
    "pong": ["seq", "t", "dropped", "v"],
    "status": ["t", "motors_stopped", "reason", "cmd_seq", "v"],
}  # fmt: skip
VALID = {
    "frame": P.to_wire(bound_frames()[0]),
    "cmd": P.to_wire(bound_commands()[0]),
    "ping": P.to_wire(P.Ping(1, 1.0)),
    "pong": P.to_wire(P.Pong(1, 1.0, 2)),
    "status": P.to_wire(P.Status(1.0, True, "watchdog", 3)),
}


def _agree(d: dict) -> None:
    """The fast path builds what the general parser builds, or leaves ``d`` to it; the whole
    of ``from_wire`` (and the driver's decode of bytes) gives the general parser's outcome."""
    kind = d.get("type")
    hot = HOT.get(kind) if isinstance(kind, str) else None
    want = general_outcome(d)
    v = d.get("v")
    if hot is not None and type(v) is int and v == 1:  # the header is from_wire's to check
        got = hot(d)
        assert (hot(d, False) is True) == (got is not None)
        if got is not None:
            assert got == want
    try:
        assert P.from_wire(d) == want
    except P.BadMessage as e:
        assert want == ("bad", e.reason)
    try:
        data = msgpack.packb(d, use_bin_type=True)
    except (OverflowError, ValueError, TypeError):
        return
    try:
        unpacked = P.unpack(data)
    except P.BadMessage:
        return  # refused before either parser sees it
    want = general_outcome(unpacked)
    try:
        assert P.decode(data) == want
    except P.BadMessage as e:
        assert want == ("bad", e.reason)


VECTORS = [
    ("frame", ("robot_pose",), (P.POS_MAX, P.POS_MAX, P.HEADING_MAX)),
    ("frame", ("odometry",), (P.VEL_MAX, P.VEL_MAX, P.OMEGA_MAX_WIRE)),
    ("frame", ("ball",), (P.POS_MAX, P.POS_MAX)),
    ("frame", ("truth", "robot"), (P.POS_MAX, P.POS_MAX, P.HEADING_MAX, P.VEL_MAX, P.VEL_MAX,
                                   P.OMEGA_MAX_WIRE)),
    ("frame", ("truth", "ball"), (P.POS_MAX, P.POS_MAX, P.VEL_MAX, P.VEL_MAX)),
    ("cmd", ("face",), (P.POS_MAX, P.POS_MAX)),
]  # fmt: skip
SCALARS = [
    ("frame", ("seq",), 0, P.SEQ_MAX), ("frame", ("t",), 0.0, P.T_MAX),
    ("frame", ("cmd_seq",), -1, P.SEQ_MAX),
    ("frame", ("episode", "id"), 0, P.SEQ_MAX), ("frame", ("episode", "cycle"), 0, P.SEQ_MAX),
    ("frame", ("episode", "time"), 0.0, P.T_MAX),
    ("frame", ("episode", "reset_seq"), -1, P.SEQ_MAX), ("frame", ("truth", "t"), 0.0, P.T_MAX),
    ("cmd", ("seq",), 0, P.SEQ_MAX), ("cmd", ("t",), 0.0, P.T_MAX),
    ("cmd", ("frame_seq",), -1, P.SEQ_MAX),
    ("cmd", ("ax",), -P.ACC_MAX_WIRE, P.ACC_MAX_WIRE),
    ("cmd", ("ay",), -P.ACC_MAX_WIRE, P.ACC_MAX_WIRE),
    ("ping", ("seq",), 0, P.SEQ_MAX), ("ping", ("t",), 0.0, P.T_MAX),
    ("pong", ("seq",), 0, P.SEQ_MAX), ("pong", ("t",), 0.0, P.T_MAX),
    ("pong", ("dropped",), 0, P.SEQ_MAX),
    ("status", ("t",), 0.0, P.T_MAX), ("status", ("cmd_seq",), -1, P.SEQ_MAX),
]  # fmt: skip


def _with(kind: str, path: tuple[str, ...], value: object) -> dict:
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in VALID[kind].items()}
    target = d
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    return d


def _near(x: float | int) -> list[object]:
    """``x``, the numbers either side of it, and it as the other kind of number."""
    if isinstance(x, int):
        return [x, x - 1, x + 1, float(x), True, False]
    return [x, math.nextafter(x, math.inf), math.nextafter(x, -math.inf), int(x)]


@pytest.mark.parametrize("kind,path,bounds", VECTORS, ids=lambda v: str(v))
def test_each_element_of_each_vector_at_and_beyond_its_bounds(kind, path, bounds):
    ok = [0.0] * len(bounds)
    for i, b in enumerate(bounds):
        for x in (b, -b):
            for value in [*_near(x), math.nan, math.inf, -math.inf, None, "1", [1.0]]:
                vec = list(ok)
                vec[i] = value
                _agree(_with(kind, path, vec))
    for n in range(len(bounds) + 2):
        _agree(_with(kind, path, [0.0] * n))
    for value in (None, (0.0,) * len(bounds), {"0": 0.0}, 0.0):
        _agree(_with(kind, path, value))


@pytest.mark.parametrize("kind,path,lo,hi", SCALARS, ids=lambda v: str(v))
def test_each_number_at_and_beyond_its_bounds(kind, path, lo, hi):
    for value in [*_near(lo), *_near(hi), math.nan, math.inf, -math.inf, None, "0", [0], {}]:
        _agree(_with(kind, path, value))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(HOT_FIELDS)), st.data())
def test_the_fast_path_agrees_with_the_general_parser_on_single_field_mutations(kind, data):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in VALID[kind].items()}
    key = data.draw(st.sampled_from(HOT_FIELDS[kind]))
    action = data.draw(st.sampled_from(["value", "vector", "drop"]))
    if action == "drop":
        d.pop(key, None)
    else:
        d[key] = data.draw(values if action == "value" else vectors | st.sampled_from(EDGES))
    _agree(d)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(HOT_FIELDS)), st.data())
def test_the_fast_path_agrees_on_mutations_inside_episode_and_truth(kind, data):
    d = P.to_wire(bound_frames()[1])
    part = data.draw(st.sampled_from(["episode", "truth"]))
    sub = dict(d[part])
    key = data.draw(st.sampled_from([*sub, "x"]))
    sub[key] = data.draw(values | vectors | st.sampled_from(EDGES))
    if data.draw(st.booleans()):
        sub[data.draw(st.integers(0, 3))] = 1  # a key that is not a string  # type: ignore[index]
    d[part] = sub
    _agree(d)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(sorted(HOT_FIELDS)),
    st.dictionaries(st.sampled_from(sorted({k for v in HOT_FIELDS.values() for k in v})),
                    values, max_size=10),
)  # fmt: skip
def test_the_fast_path_agrees_on_random_maps_of_real_field_names(kind, fields):
    _agree({"type": kind, "v": 1, **fields})


@settings(max_examples=200, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.none() | st.tuples(st.floats(-200, 200), st.floats(-200, 200)),
    st.integers(-2, 2**63),
)
def test_the_encoder_refuses_exactly_what_the_general_parser_refuses(ax, ay, face, seq):
    msg = P.Command(seq, DriveCommand(ax, ay, False, face), -1, 0.0)
    try:
        general(P.to_wire(msg))
        ok = True
    except P.BadMessage:
        ok = False
    if ok:
        assert P.decode(P.encode(msg)) == msg
    else:
        with pytest.raises(ValueError):
            P.encode(msg)


# ------------------------------------------------------------------ nothing sent is decoded


def _no_decoding(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*a, **k):
        raise AssertionError("a message this side sends was decoded again")

    monkeypatch.setattr(decode_module, "unpack", refuse)
    monkeypatch.setattr(decode_module, "decode", refuse)
    monkeypatch.setattr(msgpack, "unpackb", refuse)


def test_neither_side_decodes_what_it_sends(monkeypatch):
    from drivers.client import Driver
    from drivers.robot.backends import DummyBackend
    from drivers.robot.bridge import Bridge

    class Sink:
        def __init__(self) -> None:
            self.sent: list = []

        def send(self, data, flags=0):
            self.sent.append(data)

        def send_multipart(self, parts, flags=0):
            self.sent.append(parts[1])

    d = Driver("tcp://127.0.0.1:1")
    d.welcome = P.Welcome(1, "fake", "robot", "realtime")
    d.sock = Sink()  # type: ignore[assignment]
    b = Bridge(DummyBackend(), "tcp://127.0.0.1:1", mode="lockstep")
    b.sock = Sink()  # type: ignore[assignment]
    b.peer = b"ctl"
    _no_decoding(monkeypatch)
    assert d.send(DriveCommand(1.0, 0.5, face=(2.0, 0.0)), 3) == 1
    assert d.send(DriveCommand(math.nan, 0.0), 4) == 2  # replaced by a stop, not decoded
    assert d.counts["invalid_command"] == 1
    b._send_frame()
    b._send_status("command")
    monkeypatch.undo()
    cmds = [P.decode(x) for x in d.sock.sent]  # type: ignore[attr-defined]
    assert cmds[0].cmd == DriveCommand(1.0, 0.5, face=(2.0, 0.0)) and cmds[1].cmd.brake
    frame, status = (P.decode(x) for x in b.sock.sent)  # type: ignore[attr-defined]
    assert isinstance(frame, P.Frame) and frame.sensor.odometry == (0.0, 0.0, 0.0)
    assert isinstance(status, P.Status) and status.reason == "command"
