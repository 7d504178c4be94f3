"""The one control loop on a real driver, for tests of the link: what reaches the robot.

:class:`SentLog` is the driver as the loop's link, keeping every command the loop sends;
:func:`step_loop` runs a controller step in :class:`tribots.runtime.loop.ControlLoop`, as
``tribots drive`` does.
"""

from drivers.client import Driver
from tribots.core.types import DriveCommand
from tribots.runtime.loop import ControlLoop
from tribots.runtime.step_controller import Step, StepController


class SentLog:
    """A driver that remembers each command sent through it: (command, frame seq, seq)."""

    def __init__(self, driver: Driver) -> None:
        self.driver = driver
        self.sent: list[tuple[DriveCommand, int, int | None]] = []

    @property
    def stale(self) -> bool:
        return self.driver.stale

    def poll(self, timeout: float = 0.0):
        return self.driver.poll(timeout)

    def send(self, cmd: DriveCommand, frame_seq: int = -1) -> int | None:
        seq = self.driver.send(cmd, frame_seq)
        self.sent.append((cmd, frame_seq, seq))
        return seq


def step_loop(driver: Driver, step: Step) -> tuple[SentLog, ControlLoop]:
    """The loop of ``tribots drive`` around ``step``, cycled by the test (``loop.cycle()``)."""
    link = SentLog(driver)
    loop = ControlLoop(link, StepController(step), manage_gc=False, silence_limit=None)
    return link, loop


def without_transport_heartbeats(monkeypatch) -> None:
    """Sockets of the link made from now on without ZMTP heartbeats (for a flood test).

    The heartbeat drops a connection that has received nothing for 300 ms; a socket whose
    receive queue is full reads nothing from its connection, so a flood that a loaded machine
    lets the reader fall behind on can cost the connection itself. That is the transport's
    dead-peer check, not what a flood test asks about (what is handed out, dropped, counted)."""
    import zmq

    import drivers.client
    import drivers.conformance.client
    import drivers.robot.bridge
    from drivers.security import configure

    def quiet(sock: zmq.Socket, hwm: int = 16) -> None:
        configure(sock, hwm)
        sock.setsockopt(zmq.HEARTBEAT_IVL, 0)

    for module in (drivers.client, drivers.conformance.client, drivers.robot.bridge):
        monkeypatch.setattr(module, "configure", quiet)
