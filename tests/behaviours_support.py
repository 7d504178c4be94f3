"""Helpers shared by the tests of the behaviours (test_behaviours_*.py): scripted behaviours,
world states, and a tiny policy trained on the spot (seconds, not the shipped 25 M steps)."""

import math
from pathlib import Path

from behaviours.base import Behaviour
from sim.presets import get_preset
from tribots.core.policyfile import PolicyFile, save_policy
from tribots.core.types import BallState, DriveCommand, RobotState, WorldState
from tribots.learning.train import MapSpec, paper_map, train


def world(
    t: float = 0.0,
    robot: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    ball: tuple[float, float, float, float] | None = (2.0, 0.0, -1.0, 0.0),
    stale: bool = False,
) -> WorldState:
    """A world state: robot (x, y, heading, vx, vy, omega), ball (x, y, vx, vy) or None."""
    return WorldState(
        t=t,
        robot=RobotState(*robot),
        ball=None if ball is None else BallState(*ball),
        stale=stale,
    )


class Scripted(Behaviour):
    """A behaviour whose invocation and commitment are set from outside; it counts its hooks
    and the commands asked of it, and commands an acceleration that names it (``ax = tag``)."""

    def __init__(self, name: str, tag: float = 0.0, inv: bool = False, com: bool | None = None):
        super().__init__(name)
        self.tag = tag
        self.inv = inv
        self.com = com
        self.gains = 0
        self.losses = 0
        self.commands = 0
        self.sent_count = 0
        self.events: list[str] = []

    def set(self, inv: bool, com: bool | None = None) -> "Scripted":
        self.inv = inv
        self.com = com
        return self

    def invocation(self, world: WorldState) -> bool:
        if not self.inv:
            self.why = f"{self.name} says no"
        return self.inv

    def commitment(self, world: WorldState) -> bool:
        c = self.inv if self.com is None else self.com
        if not c:
            self.why = f"{self.name} gives up"
        return c

    def gain_control(self, world: WorldState) -> None:
        self.gains += 1
        self.events.append("gain")

    def lose_control(self, world: WorldState) -> None:
        self.losses += 1
        self.events.append("lose")

    def sent(self, command: DriveCommand, world: WorldState) -> None:
        self.sent_count += 1

    def command(self, world: WorldState) -> DriveCommand:
        self.commands += 1
        return DriveCommand(self.tag, 0.0)

    @property
    def in_control(self) -> bool:
        return self.gains - self.losses == 1


def tiny_policy(
    path: Path, preset_name: str = "lattice", steps: int = 40_000, compensate: bool = False
) -> Path:
    """Train a small lattice map over the paper's working area of ``preset_name`` and save it."""
    preset = get_preset(preset_name)
    paper = paper_map(preset, "lattice")
    spec = MapSpec("lattice", paper.lo, paper.hi, (5, 4, 4, 4, 3), True)
    r = train(preset, spec, steps, 1, compensate=compensate)
    save_policy(path, PolicyFile(r.qmap, True, preset.name, {"steps": steps}, compensate))
    return path


def toml_str(p: Path) -> str:
    """A path as a TOML literal string."""
    s = p.as_posix()
    assert "'" not in s
    return f"'{s}'"


def rolling_at_robot(d: float = 2.0, speed: float = 1.5, angle_deg: float = 0.0) -> WorldState:
    """Robot at rest at the origin facing +x; ball at (d, 0) rolling at ``speed`` towards it,
    ``angle_deg`` off straight."""
    a = math.radians(angle_deg)
    return world(ball=(d, 0.0, -speed * math.cos(a), speed * math.sin(a)))
