"""The wire protocol (docs/protocol.md): encoding, strict validation, limits, versions.

No sockets here: every message type round-trips, every kind of bad input is refused with a
BadMessage (and nothing else), and hypothesis feeds the decoder random bytes and random
msgpack structures.
"""

import logging
import math
import re
from pathlib import Path

import msgpack
import pytest
import zmq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers import protocol as P
from drivers.client import Driver
from tribots.core.types import DriveCommand, SensorFrame

DOC = Path(__file__).resolve().parents[1] / "docs" / "protocol.md"


def frame_msg(**over) -> dict:
    d = P.to_wire(
        P.Frame(
            SensorFrame(7, 0.28, (1.0, -2.0, 0.5), (0.5, 0.25, -1.0), (3.0, 1.0), False),
            cmd_seq=6,
            episode=P.EpisodeInfo(0, 7, "running", 0.28, -1),
            truth=P.Truth(0.28, (1.0, -2.0, 0.5, 0.5, 0.25, -1.0), (3.0, 1.0, -0.5, 0.0)),
        )
    )
    d.update(over)
    return d


def cmd_msg(**over) -> dict:
    d = P.to_wire(P.Command(3, DriveCommand(1.0, -2.0, face=(3.0, 1.0)), 2, 10.0))
    d.update(over)
    return d


ALL_MESSAGES = [
    P.Hello((1, 2), "ctl", True),
    P.Welcome(
        1,
        "bridge",
        "sim",
        "lockstep",
        capabilities=("reset", "truth"),
        sim=P.SimInfo("delay", 2.5, 3, 1, True, 3.0),
    ),
    P.Welcome(1, "bridge", "robot", "realtime"),
    P.Frame(SensorFrame(0, 0.0, None, (0.0, 0.0, 0.0), None, True)),
    P.decode(msgpack.packb(frame_msg())),
    P.Command(1, DriveCommand(0.5, 0.25)),
    P.Command(2, DriveCommand.stop(), -1, 1.0),
    P.Status(1.0, True, "watchdog", 5),
    P.Ping(3, 1.5),
    P.Pong(3, 1.5, 12),
    P.Reset(1),
    P.Reset(2, state=P.InitialState((0, 0, 0, 1, 0, 0), (2, 0, -1, 0))),
    P.Reset(3, case=P.CaseRef(2006, 50000, 49999)),
    P.Error("version", "no common version", (1,), 4),
    P.Bye(),
]


@pytest.mark.parametrize("msg", ALL_MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(msg):
    data = P.encode(msg)
    assert len(data) <= P.MAX_MESSAGE_BYTES
    back = P.decode(data)
    if isinstance(msg, P.Reset) and msg.state is not None:
        assert back.state.robot == tuple(float(x) for x in msg.state.robot)
    else:
        assert back == msg


def test_doc_example_bytes_are_what_the_encoder_writes():
    """The hex dump in docs/protocol.md is the real encoding of its example command."""
    text = DOC.read_text()
    block = text.split("Example, a command (111 bytes)")[1].split("```")[1]
    doc_bytes = bytes.fromhex(" ".join(re.findall(r"\b[0-9a-f]{2}\b", block)))
    msg = P.Command(42, DriveCommand(1.5, -0.5, face=(2.0, 0.25)), 41, 12.5)
    assert P.encode(msg) == doc_bytes
    assert len(doc_bytes) == 111
    assert P.decode(doc_bytes) == msg


def test_direction_is_checked():
    data = P.encode(P.Command(1, DriveCommand(0.0, 0.0)))
    assert isinstance(P.decode(data, accept=P.ROBOT_ACCEPTS), P.Command)
    with pytest.raises(P.BadMessage) as e:
        P.decode(data, accept=P.CONTROLLER_ACCEPTS)
    assert e.value.reason == "unexpected"


def reason_of(data: bytes, **kw) -> str:
    with pytest.raises(P.BadMessage) as e:
        P.decode(data, **kw)
    return e.value.reason


@pytest.mark.parametrize(
    "data,reason",
    [
        (b"", "decode"),
        (b"\xc1", "decode"),
        (b"\xff\xfe garbage", "decode"),
        (msgpack.packb(cmd_msg()) + b"\x00", "decode"),
        (b"x" * (P.MAX_MESSAGE_BYTES + 1), "size"),
        (msgpack.packb([1, 2, 3]), "structure"),
        (msgpack.packb({1: 2}), "decode"),
        (msgpack.packb({"type": "cmd"}), "field"),
        (msgpack.packb({"type": 5, "v": 1}), "field"),
        (msgpack.packb({"type": "teleport", "v": 1}), "type"),
        (msgpack.packb(msgpack.ExtType(5, b"abc")), "decode"),
        (msgpack.packb({"type": "cmd", "v": 1, "x": msgpack.ExtType(1, b"")}), "decode"),
        (msgpack.packb({"type": "cmd", "v": 1, "pad": "x" * 300}), "decode"),
    ],
    ids=[
        "empty",
        "reserved byte",
        "garbage",
        "trailing",
        "oversized",
        "array",
        "int key",
        "no v",
        "type not str",
        "unknown type",
        "ext",
        "nested ext",
        "long string",
    ],
)
def test_malformed_input_is_refused(data, reason):
    assert reason_of(data) == reason


def test_every_truncation_of_a_valid_frame_is_refused():
    data = msgpack.packb(frame_msg())
    for n in range(len(data)):
        with pytest.raises(P.BadMessage):
            P.decode(data[:n])


CMD_NUMERIC = ["ax", "ay", "t"]
FRAME_VECTORS = ["robot_pose", "odometry", "ball"]


@pytest.mark.parametrize("key", CMD_NUMERIC)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_fields_are_refused(key, bad):
    assert reason_of(msgpack.packb(cmd_msg(**{key: bad}))) == "range"


@pytest.mark.parametrize("key", FRAME_VECTORS)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_frame_fields_are_refused(key, bad):
    d = frame_msg()
    d[key] = [bad] + d[key][1:]
    assert reason_of(msgpack.packb(d)) == "range"


def test_non_finite_nested_fields_are_refused():
    d = frame_msg()
    d["truth"]["ball"][2] = math.nan
    assert reason_of(msgpack.packb(d)) == "range"
    d = frame_msg()
    d["episode"]["time"] = math.inf
    assert reason_of(msgpack.packb(d)) == "range"
    assert reason_of(msgpack.packb(cmd_msg(face=[math.nan, 0.0]))) == "range"


@pytest.mark.parametrize(
    "over,reason",
    [
        ({"ax": "fast"}, "field"),
        ({"ax": True}, "field"),
        ({"ax": None}, "field"),
        ({"ax": [1.0]}, "field"),
        ({"brake": 0}, "field"),
        ({"brake": "yes"}, "field"),
        ({"seq": 1.0}, "field"),
        ({"seq": True}, "field"),
        ({"seq": -1}, "range"),
        ({"seq": 2**64 - 1}, "range"),
        ({"frame_seq": -2}, "range"),
        ({"face": [1.0]}, "field"),
        ({"face": [1.0, 2.0, 3.0]}, "field"),
        ({"face": {"x": 1.0}}, "field"),
        ({"face": [1e3, 0.0]}, "range"),
        ({"ax": 1e6}, "range"),
        ({"ax": 20.5}, "range"),
        ({"t": -1.0}, "range"),
        ({"v": 0}, "version"),
        ({"v": 2}, "version"),
        ({"v": "1"}, "field"),
    ],
)
def test_wrong_types_and_ranges_in_a_command(over, reason):
    assert reason_of(msgpack.packb(cmd_msg(**over))) == reason


@pytest.mark.parametrize("key", ["seq", "t", "frame_seq", "ax", "ay", "brake", "face"])
def test_every_command_key_is_required(key):
    d = cmd_msg()
    del d[key]
    assert reason_of(msgpack.packb(d)) == "field"


@pytest.mark.parametrize(
    "key", ["seq", "t", "robot_pose", "odometry", "ball", "motors_stopped", "cmd_seq"]
)
def test_every_frame_key_is_required(key):
    d = frame_msg()
    del d[key]
    assert reason_of(msgpack.packb(d)) == "field"


def test_optional_and_nullable_frame_fields():
    d = frame_msg(robot_pose=None, ball=None)
    del d["episode"], d["truth"]
    f = P.decode(msgpack.packb(d))
    assert f.sensor.robot_pose is None and f.sensor.ball is None and f.episode is None
    assert reason_of(msgpack.packb(frame_msg(odometry=None))) == "field"
    assert reason_of(msgpack.packb(frame_msg(episode={"id": 0}))) == "field"
    assert reason_of(msgpack.packb(frame_msg(episode=[1]))) == "field"
    ep = frame_msg()["episode"] | {"outcome": "won"}
    assert reason_of(msgpack.packb(frame_msg(episode=ep))) == "range"


def test_unknown_keys_are_ignored_and_ints_count_as_numbers():
    f = P.decode(msgpack.packb(cmd_msg(ax=2, extra={"future": True})))
    assert f.cmd.ax == 2.0 and isinstance(f.cmd.ax, float)


def test_old_protocol_version_hello_gets_no_version_and_other_messages_are_dropped():
    hello = P.decode(msgpack.packb({**P.to_wire(P.Hello((0,), "old")), "v": 0}))
    assert hello.versions == (0,) and P.pick_version(hello.versions) is None
    assert P.pick_version((1, 7)) == 1
    assert reason_of(msgpack.packb(frame_msg(v=0))) == "version"
    assert reason_of(msgpack.packb({**P.to_wire(P.Ping(1)), "v": 0})) == "version"
    w = {**P.to_wire(P.Welcome(1, "b", "sim", "realtime")), "v": 5}
    assert reason_of(msgpack.packb(w)) == "version"


def test_reset_validation():
    ok = P.to_wire(P.Reset(1, case=P.CaseRef(1, 10, 9)))
    assert P.decode(msgpack.packb(ok)).case.index == 9
    bad = P.to_wire(P.Reset(1, case=P.CaseRef(1, 10, 9)))
    bad["case"]["index"] = 10
    assert reason_of(msgpack.packb(bad)) == "range"
    # both a state and a case: well-formed, so it decodes, and the robot side answers it with
    # bad_reset (tests/test_reset_bounds.py) rather than dropping it unanswered
    both = P.to_wire(P.Reset(1, state=P.InitialState((0,) * 6, (1, 0, 0, 0))))
    both["case"] = {"seed": 1, "count": 1, "index": 0}
    r = P.decode(msgpack.packb(both))
    assert r.state is not None and r.case == P.CaseRef(1, 1, 0)


def test_encode_refuses_what_the_peer_would_drop():
    with pytest.raises(ValueError, match="finite"):
        P.encode(P.Command(1, DriveCommand(math.nan, 0.0)))
    with pytest.raises(ValueError, match="outside"):
        P.encode(P.Command(1, DriveCommand(100.0, 0.0)))
    with pytest.raises(ValueError):
        P.encode(P.Frame(SensorFrame(1, 0.0, (500.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)))


def test_drop_counter_logs_a_clear_line_once_a_second(caplog):
    drops = P.DropCounter("bridge", logging.getLogger("test.drops"))
    with caplog.at_level(logging.WARNING, logger="test.drops"):
        for _ in range(50):
            drops.drop(P.BadMessage("range", "cmd: 'ax' is nan"), "controller 'x'")
        drops.drop(P.BadMessage("decode", "truncated msgpack"), "controller 'x'")
    assert drops.total == 51 and drops.by_reason == {"range": 50, "decode": 1}
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert lines[0] == (
        "bridge: dropped a bad message from controller 'x' (range: cmd: 'ax' is nan); "
        "1 dropped so far"
    )
    assert "decode: truncated msgpack" in lines[1] and "51 dropped so far" in lines[1]


# ------------------------------------------------------------------ property-based


class FeedSocket:
    """Stands in for the driver's socket: hands it the given messages, then nothing."""

    def __init__(self, messages: list[bytes]) -> None:
        self.messages = list(messages)
        self.sent: list[bytes] = []

    def recv_multipart(self, flags: int = 0) -> list[bytes]:
        if not self.messages:
            raise zmq.Again()
        return [self.messages.pop(0)]

    def send(self, data: bytes, flags: int = 0) -> None:
        self.sent.append(data)


def _driver_receives(data: bytes) -> Driver:
    """A driver in session that has taken ``data`` off its socket (its receive path)."""
    d = Driver("tcp://127.0.0.1:1")
    d.welcome = P.Welcome(1, "fake", "robot", "realtime")
    d.sock = FeedSocket([data])  # type: ignore[assignment]
    d._drain()
    return d


def _decode_never_raises_anything_else(data: bytes) -> str | None:
    """Decode ``data``: a BadMessage (its reason returned) or a message that encodes again;
    and the driver receiving it counts exactly that drop, or none when it is valid for it."""
    try:
        msgpack.unpackb(data, raw=False, strict_map_key=False)
        msgpack_ok = True
    except Exception:  # noqa: BLE001 - anything msgpack itself refuses
        msgpack_ok = False
    reason = None
    try:
        msg = P.decode(data)
    except P.BadMessage as e:
        assert e.reason in {
            "size",
            "decode",
            "structure",
            "version",
            "type",
            "field",
            "range",
        }
        assert msgpack_ok or e.reason == "decode", e  # not msgpack: refused as such
        reason = e.reason
    else:
        # whatever got through is a well-formed message that encodes again
        assert P.decode(P.encode(msg, getattr(msg, "version", 1))) is not None
    try:
        P.decode(data, accept=P.CONTROLLER_ACCEPTS)
        for_driver = None
    except P.BadMessage as e:
        for_driver = e.reason
    d = _driver_receives(data)
    assert dict(d.drops.by_reason) == ({for_driver: 1} if for_driver else {})
    assert d.drops.total == (1 if for_driver else 0)
    return reason


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=600))
def test_random_bytes_never_crash_the_decoder(data):
    _decode_never_raises_anything_else(data)


msgpack_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=5)
        | st.dictionaries(st.text(max_size=12) | st.integers(), inner, max_size=5)
    ),
    max_leaves=20,
)
field_names = st.sampled_from(
    [
        "type",
        "v",
        "seq",
        "t",
        "ax",
        "ay",
        "brake",
        "face",
        "frame_seq",
        "robot_pose",
        "odometry",
        "ball",
        "motors_stopped",
        "cmd_seq",
        "episode",
        "truth",
        "versions",
        "name",
        "state",
        "case",
        "code",
    ]
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(["cmd", "frame", "hello", "welcome", "reset", "status", "pong", "error"]),
    st.dictionaries(field_names, msgpack_values, max_size=8),
)
def test_random_maps_of_real_field_names_never_crash_the_decoder(kind, fields):
    d = {"type": kind, "v": 1, **fields}
    try:
        data = msgpack.packb(d, use_bin_type=True, strict_types=False)
    except (OverflowError, ValueError, TypeError):
        return
    _decode_never_raises_anything_else(data)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from([cmd_msg, frame_msg]),
    st.sampled_from(
        ["seq", "t", "ax", "ay", "brake", "face", "frame_seq", "robot_pose", "ball", "odometry"]
    ),
    msgpack_values,
)
def test_any_single_field_mutation_is_either_valid_or_refused(make, key, value):
    d = make()
    d[key] = value
    try:
        data = msgpack.packb(d, use_bin_type=True)
    except (OverflowError, ValueError, TypeError):
        return
    # the rest of the message is valid: only that field can be refused, by type or range,
    # or, holding a map with a key that is not a string, as not the protocol's msgpack
    reason = _decode_never_raises_anything_else(data)
    if _has_a_key_not_a_string(value):
        assert reason == "decode"
    else:
        assert reason in {None, "field", "range"}


def _has_a_key_not_a_string(v: object) -> bool:
    if isinstance(v, dict):
        return any(not isinstance(k, str) or _has_a_key_not_a_string(x) for k, x in v.items())
    if isinstance(v, list):
        return any(_has_a_key_not_a_string(x) for x in v)
    return False


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-20, 20),
    st.floats(-20, 20),
    st.booleans(),
    st.none() | st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    st.integers(0, 2**63 - 1),
)
def test_valid_commands_round_trip_exactly(ax, ay, brake, face, seq):
    msg = P.Command(seq, DriveCommand(ax, ay, brake, face), -1, 0.0)
    assert P.decode(P.encode(msg)) == msg
