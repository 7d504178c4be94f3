"""The bridge collects garbage at moments of its own (drivers/robot/bridge.py, GC_EVERY).

While it serves, automatic collection is off and start-up is frozen; the young generations are
collected once every GC_EVERY messages received, after they are handled (a command's frame has
gone out), everything every fiftieth time; the interpreter's setting comes back afterwards.
Driven through the serve loop with a fake socket, so the counts are exact.
"""

import gc
import threading

import pytest
import zmq

from drivers import protocol as P
from drivers.robot.backends import DummyBackend
from drivers.robot.bridge import GC_EVERY, Bridge
from tribots.core.types import DriveCommand


class FakeSocket:
    """Gives the queued messages one by one, then stops the bridge; keeps what is sent."""

    def __init__(self, messages: list[list[bytes]], stop: threading.Event) -> None:
        self.messages, self.stop, self.sent = list(messages), stop, []

    def recv_within(self, timeout_ms: int, routed: bool = False) -> list[bytes] | None:
        try:
            return self.recv_routed(zmq.NOBLOCK)
        except zmq.Again:
            return None

    def recv_routed(self, flags=0) -> list[bytes]:
        if not self.messages:
            self.stop.set()
            raise zmq.Again()
        return self.messages.pop(0)

    def send_multipart(self, parts, flags=0) -> None:
        self.sent.append(parts)

    def close(self, linger=0) -> None:
        pass


class NoMore:
    def poll(self, timeout=0):
        return []


class Watching(DummyBackend):
    """A dummy robot that notes whether automatic collection was on at each step."""

    def __init__(self) -> None:
        super().__init__()
        self.gc_on: list[bool] = []

    def step(self, cmd) -> None:
        self.gc_on.append(gc.isenabled())
        super().step(cmd)


def serve(commands: int, manage_gc: bool = True) -> tuple[Bridge, Watching, list[int]]:
    """A lockstep bridge fed a hello and ``commands`` commands; the generations it collected."""
    stop = threading.Event()
    ident = b"\x00ctl"
    msgs = [[ident, P.encode(P.Hello(name="t"))]]
    msgs += [
        [ident, P.encode(P.Command(i + 1, DriveCommand(0.5, 0.0), i, 0.0))] for i in range(commands)
    ]
    backend = Watching()
    b = Bridge(backend, "tcp://127.0.0.1:*", mode="lockstep", manage_gc=manage_gc)
    b.sock, b._poller, b.bound = FakeSocket(msgs, stop), NoMore(), "fake"  # type: ignore[assignment]
    collected: list[int] = []

    def note(phase: str, info: dict) -> None:
        if phase == "start":
            collected.append(info["generation"])

    gc.callbacks.append(note)
    try:
        b.run(stop=stop, max_seconds=30.0)
    finally:
        gc.callbacks.remove(note)
    # welcome and frame; the motors' status at the first command; a frame per command
    assert len(b.sock.sent) == commands + 3
    return b, backend, collected


@pytest.mark.parametrize("received,young", [(GC_EVERY - 1, 0), (GC_EVERY, 1), (2 * GC_EVERY, 2)])
def test_the_young_generations_are_collected_once_every_gc_every_messages(received, young):
    was = gc.isenabled()
    _, backend, collected = serve(received - 1)  # the hello is a message received too
    assert collected == [1] * young
    assert not any(backend.gc_on)  # automatic collection off while serving
    assert gc.isenabled() == was  # and the interpreter's setting back


def test_every_fiftieth_collection_is_of_everything():
    _, _, collected = serve(50 * GC_EVERY - 1)
    assert collected == [1] * 49 + [2]


def test_without_managing_the_interpreter_collects_as_it_would():
    _, backend, collected = serve(3 * GC_EVERY, manage_gc=False)
    assert all(backend.gc_on)
    assert gc.isenabled()
