"""The driver in lockstep stops reading after a frame; in real time it reads on (newest only).

A lockstep robot side answers each command with one frame, so after it nothing more is
expected: the driver stops reading without asking the socket again, and what is behind it (a
ping, a second frame) is read by the next poll, which still hands out the newest frame only.
In real time it drains what is there and keeps only the newest frame. Driven with a fake
socket: exact counts.
"""

import zmq

from drivers import protocol as P
from drivers.client import Driver
from tribots.core.types import SensorFrame


class Queue:
    """The driver's socket and poller in one: the queued messages, then nothing."""

    def __init__(self, messages: list[bytes]) -> None:
        self.messages = list(messages)

    def recv_multipart(self, flags: int = 0) -> list[bytes]:
        if not self.messages:
            raise zmq.Again()
        return [self.messages.pop(0)]

    def send(self, data: bytes, flags: int = 0) -> None:
        pass  # the driver's own pings and hellos

    def poll(self, timeout: int = 0) -> list:
        return [(self, zmq.POLLIN)] if self.messages else []


def frame(seq: int) -> bytes:
    return P.encode(P.Frame(SensorFrame(seq, 0.04 * seq, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)))


def driver(mode: str, queued: list[bytes]) -> tuple[Driver, Queue]:
    d = Driver("tcp://127.0.0.1:1")
    d.welcome = P.Welcome(1, "fake", "sim", mode)
    d._lockstep = mode == "lockstep"
    q = Queue(queued)
    d.sock, d._poller = q, q  # type: ignore[assignment]
    return d, q


def test_lockstep_stops_reading_at_a_frame_and_leaves_the_rest_for_the_next_poll():
    d, q = driver("lockstep", [frame(1), frame(2)])
    d._drain()
    assert d._pending is not None and d._pending.sensor.seq == 1
    assert len(q.messages) == 1 and d.counts["superseded"] == 0
    # a poll reads what is left before it hands out: still the newest frame only
    assert d.poll(0.0).sensor.seq == 2 and not q.messages and d.counts["superseded"] == 1


def test_realtime_reads_everything_there_and_keeps_the_newest_frame():
    d, q = driver("realtime", [frame(1), frame(2)])
    d._drain()
    assert d._pending is not None and d._pending.sensor.seq == 2
    assert not q.messages and d.counts["superseded"] == 1
