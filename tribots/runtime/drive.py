"""Running a controller step on the link through the one loop (``tribots drive``).

A controller process for tests and field checks: a :class:`drivers.client.Driver` to the
robot side, the step wrapped in a :class:`~tribots.runtime.step_controller.StepController`,
cycles by :class:`~tribots.runtime.loop.ControlLoop` (real time, or lockstep when the peer's
welcome says so), and at the end a brake and bye. With a recorder every frame and command is
logged for ``tribots replay``.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from drivers.client import Driver
from drivers.security import ClientKeys
from tribots.runtime.cycle_stats import CycleStats
from tribots.runtime.loop import ControlLoop
from tribots.runtime.session import stop_robot
from tribots.runtime.step_controller import Step, StepController

SIM_SILENCE_LIMIT_S = 5.0
"""A simulator silent this long is given up on; a robot is waited for (the link reconnects)."""


class CommandCounter:
    """The loop's episode hook for a drive: counts the commands that answered a frame, ends
    the run after ``max_commands``, and with ``reset_on_end`` asks a simulator for a new
    episode whenever a frame reports the episode over."""

    def __init__(
        self, driver: Driver, *, max_commands: int | None = None, reset_on_end: bool = False
    ) -> None:
        self.driver = driver
        self.max_commands = max_commands
        self.reset_on_end = reset_on_end
        self.commands = 0
        self.done = max_commands is not None and max_commands <= 0

    def on_frame(self, frame: Any) -> tuple[Any, bool]:
        return frame, False

    def after_cycle(self, frame: Any, world: Any, cmd: Any, leaf: str) -> None:
        self.commands += 1
        if self.max_commands is not None and self.commands >= self.max_commands:
            self.done = True
        ep = frame.episode
        if self.reset_on_end and ep is not None and ep.outcome != "running":
            self.driver.reset()

    def idle(self) -> None:
        """Nothing to print between cycles."""

    def abandon(self) -> None:
        """A lost link cuts no episode of a drive short: nothing to run again."""


@dataclass
class DriveReport:
    commands: int
    """Commands that answered a frame."""
    loop: CycleStats | None
    """The loop's figures (None if no robot side ever answered)."""
    link: dict[str, Any]
    """The driver's counters (``Driver.stats``)."""
    stopped: dict[str, bool]
    """Whether the closing brake and bye went out."""


def drive(
    endpoint: str,
    step: Step,
    *,
    seconds: float = 10.0,
    max_commands: int | None = None,
    curve: ClientKeys | None = None,
    recorder: Any = None,
    reset_on_end: bool = False,
    stop: Callable[[], bool] = lambda: False,
) -> DriveReport:
    """Run ``step`` on the robot side at ``endpoint`` for ``seconds`` (or ``max_commands``);
    waits for the robot side within that time, and ends with a brake and bye."""
    t_end = time.monotonic() + seconds
    driver = Driver(endpoint, curve=curve, recorder=recorder).open()
    hook = CommandCounter(driver, max_commands=max_commands, reset_on_end=reset_on_end)
    stats = None
    try:
        first = None
        while first is None and not stop() and time.monotonic() < t_end:
            first = driver.poll(min(0.05, max(0.0, t_end - time.monotonic())))
        if first is not None and driver.welcome is not None:
            w = driver.welcome
            loop = ControlLoop(
                driver,
                StepController(step),
                hook=hook,
                lockstep=w.mode == "lockstep",
                silence_limit=SIM_SILENCE_LIMIT_S if w.kind == "sim" else None,
                reconnect_s=0.0,
            )
            stats = loop.run(
                first_frame=first, max_seconds=max(0.0, t_end - time.monotonic()), stop=stop
            )
    finally:
        link = driver.stats()
        stopped = stop_robot(driver)
    return DriveReport(hook.commands, stats, link, stopped)
