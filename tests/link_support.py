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
