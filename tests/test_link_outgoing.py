"""A frame the bridge would send but the controller would drop (a backend's reading out of
range, NaN, or no number at all) is not sent: it is counted, and the bridge goes on; a
reading at the bound is sent. The frame goes from its fields to the wire map
(``P.frame_wire``), so this holds without a ``Frame`` being built."""

import math

import pytest

from drivers import protocol as P
from drivers.robot.backends import DummyBackend, Reading
from drivers.robot.bridge import Bridge


class Sink:
    """Stands in for the bridge's socket: keeps what is sent."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def send_multipart(self, parts, flags=0):
        self.sent.append(parts[1])


class Reads(DummyBackend):
    """A backend whose next reading has the given odometry."""

    def __init__(self) -> None:
        super().__init__()
        self.odometry: tuple = (0.0, 0.0, 0.0)

    def read(self, truth: bool = False) -> Reading:
        return Reading(0.5, (0.0, 0.0, 0.0), self.odometry, (3.0, 0.0))


def _bridge() -> tuple[Bridge, Reads]:
    backend = Reads()
    b = Bridge(backend, "tcp://127.0.0.1:1", mode="lockstep")
    b.sock = Sink()  # type: ignore[assignment]
    b.peer = b"ctl"
    return b, backend


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_reading_at_the_bound_is_sent_and_one_beyond_it_is_counted(sign):
    b, backend = _bridge()
    backend.odometry = (sign * P.VEL_MAX, 0.0, -sign * P.OMEGA_MAX_WIRE)
    b._send_frame()
    assert len(b.sock.sent) == 1 and b.counts["invalid_outgoing"] == 0  # type: ignore[attr-defined]
    f = P.decode(b.sock.sent[0])  # type: ignore[attr-defined]
    assert f.sensor.odometry == backend.odometry and f.sensor.seq == 0
    for odo in (
        (math.nextafter(sign * P.VEL_MAX, sign * math.inf), 0.0, 0.0),
        (0.0, 0.0, math.nextafter(sign * P.OMEGA_MAX_WIRE, sign * math.inf)),
        (math.nan, 0.0, 0.0),
        (0.0, 0.0),  # two numbers where three go
    ):
        backend.odometry = odo
        b._send_frame()
    assert len(b.sock.sent) == 1 and b.counts["invalid_outgoing"] == 4  # type: ignore[attr-defined]
    assert b.bad_out.total == 4 and b.counts["frame"] == 1
    backend.odometry = (0.0, 0.0, 0.0)
    b._send_frame()  # the next good reading goes out, numbered after the last frame sent
    assert P.decode(b.sock.sent[-1]).sensor.seq == 1  # type: ignore[attr-defined]


def test_a_reading_that_is_no_number_is_counted_not_raised():
    b, backend = _bridge()
    backend.odometry = ("fast", 0.0, 0.0)
    b._send_frame()
    assert b.sock.sent == [] and b.counts["invalid_outgoing"] == 1  # type: ignore[attr-defined]
