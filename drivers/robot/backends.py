"""What a bridge drives: the robot-side backend interface, and a dummy backend for tests.

A :class:`Backend` is the robot behind the bridge. Each control cycle the bridge calls
``step(cmd)`` with the command to carry out for the coming cycle (``None`` when the motors are
stopped) and then ``read()`` for the frame it sends. ``stop()`` is called the moment the
watchdog fires, so a real drive stops at once rather than at the next cycle. The simulator
(``tribots.evaluation.sim_server.SimBackend``) and the motor-board backend
(``drivers.robot.hardware.HardwareBackend``) are backends;
so is :class:`DummyBackend`, a point robot for tests of the link itself.
"""

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from drivers.protocol import EpisodeInfo, Reset, SimInfo, Truth
from tribots.core.constants import CYCLE_DT
from tribots.core.types import DriveCommand


@dataclass(frozen=True, slots=True)
class Reading:
    """One cycle's sensor readings, before the bridge numbers them and adds its own fields."""

    t: float
    robot_pose: tuple[float, float, float] | None
    odometry: tuple[float, float, float]
    ball: tuple[float, float] | None
    episode: EpisodeInfo | None = None
    """Sim-only: where the episode stands."""
    truth: Truth | None = None
    """Sim-only: the true state, sent only to a controller that asked for it."""


class ResetUnsupported(Exception):
    """The backend cannot start episodes (a real robot)."""


class SensorsUnavailable(Exception):
    """``read`` has nothing true to report this cycle (the motor board does not answer): the
    bridge sends no frame, counts it and goes on; the controller sees a silent robot."""


@runtime_checkable
class Backend(Protocol):
    """The robot side of a bridge: sensors in, motors out."""

    name: str
    kind: str
    """``sim`` or ``robot``."""
    a_max: float
    """Largest acceleration the drive carries out (m/s^2); larger commands are scaled down."""
    capabilities: tuple[str, ...]
    """Of ``reset`` (new episodes on request) and ``truth`` (true state in frames)."""
    sim_info: SimInfo | None

    def step(self, cmd: DriveCommand | None) -> None:
        """Carry out ``cmd`` for one cycle; ``None``: the motors are stopped (brake to rest)."""
        ...

    def stop(self) -> None:
        """Stop the motors now (the watchdog fired, or the controller left)."""
        ...

    def read(self, truth: bool = False) -> Reading:
        """The sensor readings now (with the true state if ``truth`` and supported)."""
        ...

    def reset(self, msg: Reset) -> None:
        """Start a new episode; ``ResetUnsupported`` or ``ValueError`` (a bad initial state)."""
        ...

    def close(self) -> None: ...


def clip_norm(ax: float, ay: float, limit: float) -> tuple[float, float]:
    """Scale (ax, ay) down to magnitude ``limit`` if it is longer."""
    n = math.hypot(ax, ay)
    if n > limit:
        return ax * limit / n, ay * limit / n
    return ax, ay


class DummyBackend:
    """A point robot that integrates the commanded accelerations; a ball lies still at (3, 0).

    For tests and benchmarks of the link: no physics, no numba, starts instantly. Time is the
    number of steps times the cycle, so it is deterministic in lockstep.
    """

    name = "dummy"
    kind = "robot"
    a_max = 4.0
    v_max = 2.5
    wall = 50.0
    capabilities: tuple[str, ...] = ()
    sim_info = None

    def __init__(self, cycle_s: float = CYCLE_DT) -> None:
        self.cycle_s = cycle_s
        self.steps = 0
        self.x = self.y = 0.0
        self.vx = self.vy = 0.0
        self.commands: list[DriveCommand | None] = []
        self.stops = 0

    def step(self, cmd: DriveCommand | None) -> None:
        self.commands.append(cmd)
        if len(self.commands) > 10_000:
            del self.commands[:5_000]
        dt = self.cycle_s
        if cmd is None or cmd.brake:
            ax, ay = -self.vx / dt, -self.vy / dt
        else:
            ax, ay = cmd.ax, cmd.ay
        ax, ay = clip_norm(ax, ay, self.a_max)
        self.vx += ax * dt
        self.vy += ay * dt
        s = math.hypot(self.vx, self.vy)
        if s > self.v_max:
            self.vx, self.vy = self.vx * self.v_max / s, self.vy * self.v_max / s
        # a walled 100 m square keeps every reading within the protocol's ranges
        self.x = min(max(self.x + self.vx * dt, -self.wall), self.wall)
        self.y = min(max(self.y + self.vy * dt, -self.wall), self.wall)
        self.steps += 1

    def stop(self) -> None:
        self.stops += 1

    def read(self, truth: bool = False) -> Reading:
        return Reading(
            t=self.steps * self.cycle_s,
            robot_pose=(self.x, self.y, 0.0),
            odometry=(self.vx, self.vy, 0.0),
            ball=(3.0, 0.0),
        )

    def reset(self, msg: Reset) -> None:
        raise ResetUnsupported("the dummy robot has no episodes")

    def close(self) -> None:
        pass
