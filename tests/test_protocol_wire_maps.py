"""The wire maps the link builds from fields (``frame_wire``, ``cmd_wire``: the bridge's frame
and the driver's command of every cycle, without their message objects) are the maps of the
messages themselves, and ``check_wire`` refuses what ``checked_wire`` refuses, at the bounds.
"""

import math

import pytest
from test_protocol_hot import bound_frames

from drivers import protocol as P
from tribots.core.types import DriveCommand


def _fields(f: P.Frame) -> tuple:
    s = f.sensor
    return (s.seq, s.t, s.robot_pose, s.odometry, s.ball, s.motors_stopped, f.cmd_seq,
            f.episode, f.truth)  # fmt: skip


@pytest.mark.parametrize("version", [P.PROTOCOL_VERSION, 7])
def test_frame_wire_is_the_frames_map_at_every_bound(version):
    frames = bound_frames()
    assert any(f.episode is not None for f in frames) and any(f.truth is not None for f in frames)
    assert any(f.sensor.robot_pose is None for f in frames)
    for f in frames:
        d = P.frame_wire(*_fields(f), version=version)
        assert d == P.to_wire(f, version) and list(d) == list(P.to_wire(f, version))
        if version == P.PROTOCOL_VERSION:
            data = P.encode(f)  # its fixed layout: another encoding of the same map
            assert P.unpack(data) == d and list(P.unpack(data)) == list(d)
            assert P.decode(P.pack_checked(P.check_wire(d))) == P.decode(data) == f


def _cmd(ax: float, ay: float = 0.0, face=None) -> DriveCommand:
    return DriveCommand(ax, ay, face=face)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_cmd_wire_is_the_commands_map_and_checked_at_its_bounds(sign):
    a, p = P.ACC_MAX_WIRE, P.POS_MAX
    for cmd in (_cmd(sign * a, -sign * a, (sign * p, -sign * p)), _cmd(0.0), DriveCommand.stop()):
        d = P.cmd_wire(P.SEQ_MAX, cmd, -1, P.T_MAX)
        assert d == P.to_wire(P.Command(P.SEQ_MAX, cmd, -1, P.T_MAX))
        assert P.decode(P.pack_checked(P.check_wire(d))).cmd == cmd
    out = math.nextafter(sign * a, sign * math.inf)
    bad = [
        _cmd(out),  # just outside the acceleration limit
        _cmd(0.0, out),
        _cmd(0.0, face=(math.nextafter(sign * p, sign * math.inf), 0.0)),
        _cmd(math.nan),
        _cmd(0.0, sign * math.inf),
    ]
    for cmd in bad:
        d = P.cmd_wire(1, cmd, 0, 1.0)
        with pytest.raises(ValueError, match="refusing to send an invalid cmd"):
            P.check_wire(d)
        with pytest.raises(ValueError, match="refusing to send an invalid cmd"):
            P.checked_wire(P.Command(1, cmd, 0, 1.0))
    for seq in (-1, P.SEQ_MAX + 1):  # a sequence number just outside its range
        with pytest.raises(ValueError, match="refusing to send an invalid cmd"):
            P.check_wire(P.cmd_wire(seq, _cmd(0.0), 0, 1.0))


def test_check_wire_refuses_a_frame_out_of_range_and_of_another_version():
    f = bound_frames()[0]
    fields = list(_fields(f))
    fields[3] = (math.nextafter(P.VEL_MAX, math.inf), 0.0, 0.0)  # odometry just outside
    with pytest.raises(ValueError, match="refusing to send an invalid frame"):
        P.check_wire(P.frame_wire(*fields))
    fields[3] = (P.VEL_MAX, 0.0, 0.0)
    assert P.check_wire(P.frame_wire(*fields))["odometry"] == [P.VEL_MAX, 0.0, 0.0]
    fields[2] = (0.0, 0.0)  # a pose of two numbers
    with pytest.raises(ValueError, match="refusing to send an invalid frame"):
        P.check_wire(P.frame_wire(*fields))


def test_the_kept_packer_packs_as_packb_after_a_failed_message_and_in_each_thread():
    import threading

    import msgpack

    f = bound_frames()[0]
    d = P.to_wire(f)
    want = msgpack.packb(d, use_bin_type=True)
    assert P.pack_checked(d) == want
    with pytest.raises(TypeError):
        P.pack_checked({"type": "frame", "bad": object()})  # fails half way through the map
    assert P.pack_checked(d) == want  # nothing of the failed one left in the buffer
    big = {"type": "error", "message": "m" * P.MAX_MESSAGE_BYTES}
    with pytest.raises(ValueError, match="size"):
        P.pack_checked(big, "error")
    assert P.pack_checked(d) == want
    out: list[bytes] = []
    threads = [threading.Thread(target=lambda: out.extend(P.pack_checked(d) for _ in range(200)))
               for _ in range(4)]  # fmt: skip
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [want] * 800
