"""The fixed layouts of frame and command (drivers/protocol/layout.py) against the general path.

The layouts are a shortcut: whatever they accept, the general path (msgpack, then the parsers)
must accept as the same message, and whatever they write must be the map the general encoder
writes. Checked for every variant at the bounds of every slot, for every byte of a message
changed, and for random messages.
"""

import math
import re
import struct

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import protocol as P
from drivers.protocol import layout as L
from tribots.core.types import DriveCommand, SensorFrame


def general(data: bytes, version: int = P.PROTOCOL_VERSION, accept=None):
    """What the general path makes of ``data``: a message, or the BadMessage it raises."""
    try:
        return P.from_wire(P.unpack(data), accept=accept, version=version)
    except P.BadMessage as e:
        return e


def frame_of(variant, seq=5, t=0.2, x=1.5, cmd_seq=4) -> P.Frame:
    pose, ball, outcome, truth = variant
    return P.Frame(
        SensorFrame(
            seq, t, (x, -2.0, 0.5) if pose else None, (0.5, -0.25, 1.0), (3.0, x) if ball else None
        ),
        cmd_seq,
        P.EpisodeInfo(2, 9, outcome, 0.36, -1) if outcome is not None else None,
        P.Truth(t, (x, 1.0, -3.0, 0.5, 0.25, -1.0), (3.0, x, -0.5, 0.0)) if truth else None,
    )


def cmd_of(face: bool, seq=3, ax=1.0) -> P.Command:
    return P.Command(seq, DriveCommand(ax, -2.0, face=(3.0, 1.0) if face else None), 2, 10.0)


ALL = [frame_of(v) for v in L.FRAME_VARIANTS] + [cmd_of(True), cmd_of(False)]


@pytest.mark.parametrize("msg", ALL, ids=lambda m: type(m).__name__)
def test_every_variant_is_written_in_its_layout_and_read_back_by_both_paths(msg):
    data = P.encode(msg)
    assert L.decode_fixed(data, P.PROTOCOL_VERSION) == msg  # the layout took it
    assert general(data) == msg
    assert P.unpack(data) == P.to_wire(msg)  # the same map as the general encoder's
    assert list(P.unpack(data)) == list(P.to_wire(msg))  # in the same order
    assert msgpack.unpackb(data) == msgpack.unpackb(P.pack(P.to_wire(msg)))


def test_the_variants_have_forty_two_layouts_of_distinct_bytes():
    lay = L.layouts(P.PROTOCOL_VERSION)
    entries = [e for es in lay.readers.values() for e in es]
    assert len(entries) == 42
    assert len({e[1].template for e in entries}) == 42


def test_another_writers_encoding_takes_the_general_path_and_the_same_message():
    msg = ALL[0]
    short = P.pack(P.to_wire(msg))  # msgpack's own: integers as short as they go
    assert short != P.encode(msg)
    assert L.decode_fixed(short, P.PROTOCOL_VERSION) is None
    assert P.decode(short) == msg


def test_direction_and_version_are_checked_as_before():
    frame, cmd = P.encode(ALL[0]), P.encode(cmd_of(True))
    for data, accept in ((frame, P.ROBOT_ACCEPTS), (cmd, P.CONTROLLER_ACCEPTS)):
        with pytest.raises(P.BadMessage, match="unexpected"):
            P.decode(data, accept=accept)
    with pytest.raises(P.BadMessage, match="version"):
        P.decode(cmd, version=7)
    other = P.encode_cmd(3, DriveCommand(1.0, 0.0), 2, 1.0, version=7)
    assert P.decode(other, version=7) == P.Command(3, DriveCommand(1.0, 0.0), 2, 1.0)
    assert L.decode_fixed(other, 7) is not None and L.decode_fixed(other, 1) is None


# ----------------------------------------------------------------------------- every byte


@pytest.mark.parametrize(
    "msg",
    [frame_of((True, True, "running", False)), frame_of((False, True, None, True)), cmd_of(True)],
    ids=["frame", "frame_truth", "cmd"],
)
def test_a_changed_byte_is_refused_by_the_layout_or_read_as_the_general_path_reads_it(msg):
    data = P.encode(msg)
    layout = next(e[1] for e in L.layouts(1).readers[len(data)] if L.decode_fixed(data, 1))
    literal = layout.mask.to_bytes(layout.size, "big")
    taken = 0
    for i in range(len(data)):
        for new in {data[i] ^ 0x01, data[i] ^ 0x80, data[i] ^ 0x7F, 0x00, 0xFF} - {data[i]}:
            bad = data[:i] + bytes([new]) + data[i + 1 :]
            fast = L.decode_fixed(bad, 1)
            if literal[i]:
                assert fast is None, f"byte {i} is a literal: {bad.hex()}"
            if fast is not None:
                taken += 1
                assert general(bad) == fast == P.decode(bad), f"byte {i} -> {new:#x}"
            want = general(bad)
            if isinstance(want, P.BadMessage):
                with pytest.raises(P.BadMessage):
                    P.decode(bad)
            else:
                assert P.decode(bad) == want
    assert taken > 0  # changed numbers within range are read, as the general path reads them


def test_a_message_cut_short_or_with_a_byte_more_is_left_to_the_general_path():
    data = P.encode(ALL[0])
    for bad in (data[:-1], data + b"\x00", data[1:]):
        assert L.decode_fixed(bad, 1) is None
        with pytest.raises(P.BadMessage):
            P.decode(bad)


# ----------------------------------------------------------------------------- the bounds


def _slot_cases():
    """(message maker, slot value just inside, just outside) for every bound of every slot."""
    up = lambda x: math.nextafter(x, math.inf)  # noqa: E731
    down = lambda x: math.nextafter(x, -math.inf)  # noqa: E731
    cases = []
    for name, lo, hi, make in [
        ("t", 0.0, P.T_MAX, lambda v: frame_of((True, True, None, False), t=v)),
        ("x", -P.POS_MAX, P.POS_MAX, lambda v: frame_of((True, True, None, False), x=v)),
        ("truth x", -P.POS_MAX, P.POS_MAX, lambda v: frame_of((False, False, None, True), x=v)),
        ("ax", -P.ACC_MAX_WIRE, P.ACC_MAX_WIRE, lambda v: cmd_of(True, ax=v)),
    ]:
        cases.append((f"{name} lo", make, lo, down(lo)))
        cases.append((f"{name} hi", make, hi, up(hi)))
    for name, lo, make in [
        ("seq", 0, lambda v: frame_of((True, True, "running", False), seq=v)),
        ("cmd_seq", -1, lambda v: frame_of((True, True, "running", False), cmd_seq=v)),
        ("cmd seq", 0, lambda v: cmd_of(False, seq=v)),
    ]:
        cases.append((f"{name} lo", make, lo, lo - 1))
        cases.append((f"{name} hi", make, P.SEQ_MAX, P.SEQ_MAX + 1))
    return cases


@pytest.mark.parametrize("make,inside,outside", [c[1:] for c in _slot_cases()],
                         ids=[c[0] for c in _slot_cases()])  # fmt: skip
def test_each_bound_just_inside_is_written_and_read_just_outside_refused_by_both(
    make, inside, outside
):
    msg = make(inside)
    data = P.encode(msg)
    assert L.decode_fixed(data, 1) == msg == general(data)
    with pytest.raises(ValueError, match="refusing to send an invalid"):
        P.encode(make(outside))


def _with_number(data: bytes, offset: int, code: str, value) -> bytes:
    return data[:offset] + struct.pack(">" + code, value) + data[offset + struct.calcsize(code) :]


def _slots_of(data: bytes) -> list[tuple[int, str, L.Slot]]:
    """(offset, struct code, slot) of every number of ``data``, in its layout."""
    layout = next(e[1] for e in L.layouts(1).readers[len(data)] if L.decode_fixed(data, 1))
    out, pos, slots = [], 0, iter(layout.slots)
    for count, code in re.findall(r"(\d*)([xqdB])", layout.struct.format):
        if code == "x":
            pos += int(count or 1)
        else:
            out.append((pos, code, next(slots)))
            pos += struct.calcsize(">" + code)
    assert pos == len(data) and next(slots, None) is None
    return out


WHOLE = [frame_of((True, True, "intercept", True)), cmd_of(True)]
"""A frame and a command with every slot their layouts have."""


@pytest.mark.parametrize("msg", WHOLE, ids=["frame", "cmd"])
def test_every_slot_at_each_of_its_bounds_is_read_as_the_general_path_reads_it(msg):
    data = P.encode(msg)
    slots = _slots_of(data)
    assert len(slots) == (27 if type(msg) is P.Frame else 8)
    for pos, code, slot in slots:
        for v in (slot.lo, slot.hi):
            at = _with_number(data, pos, code, int(v) if code != "d" else v)
            fast = L.decode_fixed(at, 1)
            assert fast is not None and fast == general(at), (slot.name, v)


@pytest.mark.parametrize("msg", WHOLE, ids=["frame", "cmd"])
def test_out_of_range_or_nan_numbers_written_into_a_layout_are_refused_by_both(msg):
    data = P.encode(msg)
    checked = 0
    for pos, code, slot in _slots_of(data):
        if code == "B":
            bad_values = [0xC0, 0x00, 0x01, 0xC4]  # nil, 0, 1, a bin's marker: not a bool
        elif code == "q":
            bad_values = [slot.lo - 1] if slot.lo > -(2**63) else []
        else:
            bad_values = [math.nan, math.inf, -math.inf, math.nextafter(slot.hi, math.inf)]
            bad_values.append(math.nextafter(slot.lo, -math.inf))
        for v in bad_values:
            bad = _with_number(data, pos, code, v)
            assert L.decode_fixed(bad, 1) is None, (slot.name, v)
            assert isinstance(general(bad), P.BadMessage), (slot.name, v)
            checked += 1
    assert checked > 10


# ----------------------------------------------------------------------------- writing


def test_what_does_not_fit_a_layout_is_refused_with_the_general_reason():
    f = ALL[0].sensor
    args = (f.seq, f.t, f.robot_pose, f.odometry, f.ball, f.motors_stopped, 4, None, None)
    assert L.frame_bytes(*args, 1) is not None
    for i, bad, reason in [
        (0, True, "seq"),  # a bool is no integer
        (0, 5.0, "seq"),  # nor is a float
        (0, np.int64(5), "seq"),  # nor numpy's
        (2, (1.0, 2.0), "robot_pose"),  # a pose of two
        (3, (1.0, "a", 2.0), "float"),  # what the general encoder's float() says
        (1, math.nan, "'t' is nan"),
    ]:
        a = list(args)
        a[i] = bad
        assert L.frame_bytes(*a, 1) is None
        with pytest.raises(ValueError, match=reason):
            P.encode_frame(*a)


def test_a_flag_of_another_type_is_left_to_the_general_encoder_which_makes_it_a_bool():
    f = ALL[0].sensor
    assert L.frame_bytes(f.seq, f.t, None, f.odometry, None, 1, 4, None, None, 1) is None
    assert P.decode(P.encode_frame(f.seq, f.t, None, f.odometry, None, 1, 4)).sensor.motors_stopped
    brake = DriveCommand(1.0, 0.0, brake=1)  # type: ignore[arg-type]
    assert L.cmd_bytes(1, brake, 0, 0.0, 1) is None
    assert P.decode(P.encode_cmd(1, brake, 0, 0.0)).cmd.brake is True


def test_numbers_of_other_types_are_written_as_floats():
    f = P.encode_frame(1, np.float64(0.5), (1, 2, np.float32(0.5)), (0.0, 0.0, 0.0), None, False, 0)
    msg = P.decode(f)
    assert msg.sensor.robot_pose == (1.0, 2.0, 0.5) and msg.sensor.t == 0.5
    assert all(type(x) is float for x in msg.sensor.robot_pose)


def test_an_invalid_command_is_refused_with_the_general_reason():
    with pytest.raises(ValueError, match="'ax' is nan"):
        P.encode_cmd(1, DriveCommand(math.nan, 0.0), 0, 0.0)
    with pytest.raises(ValueError, match="face"):
        P.encode_cmd(1, DriveCommand(1.0, 0.0, face=(1.0,)), 0, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="frame_seq"):
        P.encode_cmd(1, DriveCommand(1.0, 0.0), -2, 0.0)


_num = st.one_of(
    st.floats(-150.0, 150.0),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 100.0, -100.0, 20.0, -20.0]),
)


@settings(max_examples=300, deadline=None)
@given(
    seq=st.integers(-2, 2**63),
    t=_num,
    pose=st.one_of(st.none(), st.tuples(_num, _num, _num)),
    odo=st.tuples(_num, _num, _num),
    ball=st.one_of(st.none(), st.tuples(_num, _num)),
    stopped=st.booleans(),
    cmd_seq=st.integers(-3, 10),
    outcome=st.one_of(st.none(), st.sampled_from(P.OUTCOMES)),
)
def test_random_frames_the_layout_writes_are_what_the_general_encoder_allows(
    seq, t, pose, odo, ball, stopped, cmd_seq, outcome
):
    episode = P.EpisodeInfo(1, 2, outcome, 0.5, -1) if outcome else None
    args = (seq, t, pose, odo, ball, stopped, cmd_seq, episode, None)
    d = P.frame_wire(*args)
    try:
        P.check_wire(d)
        allowed = True
    except ValueError:
        allowed = False
    data = L.frame_bytes(*args, 1)
    assert (data is not None) == allowed
    if data is not None:
        assert P.unpack(data) == d
        assert L.decode_fixed(data, 1) == general(data) == P.decode(P.pack(d))


@settings(max_examples=300, deadline=None)
@given(data=st.binary(min_size=111, max_size=111), at=st.integers(0, 110))
def test_random_bytes_in_a_commands_length_are_never_taken_unless_the_general_path_agrees(data, at):
    real = P.encode(cmd_of(True))
    assert len(real) == 111
    for bad in (data, real[:at] + data[at:]):
        fast = L.decode_fixed(bad, 1)
        if fast is not None:
            assert general(bad) == fast
