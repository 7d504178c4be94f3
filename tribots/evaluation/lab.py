"""The paper's laboratory protocol (§4.3) as a scenario: 30 balls rolled from a ramp.

"We performed 30 experiments in our laboratory where the ball was rolling down a ramp to
achieve a certain velocity. Three different ball velocities (0, 1 and 2 m/s) and three
different geometric configurations of initial robot and ball position were used. In 10 out
of 30 experiments the robot succeeded in intercepting the ball."

The paper does not give the geometry; ours, all inside the learned policy's working area
(ball-frame x from -5.3 to 1 m, |y| up to 3.3 m, ball speed up to 3.5 m/s), robot at the
origin, at rest, facing the ball:

| configuration | ball starts | ramp points | the ball's path |
|---|---|---|---|
| ``ahead`` | 2.5 m straight ahead | at the robot | straight at the robot |
| ``ahead-left`` | 2.5 m away, 30 deg to the left | along -x | passes 1.25 m to the left |
| ``side`` | 1.5 m ahead, 2 m to the left | along -y | crosses 1.5 m in front |

Run i uses configuration ``i % 3`` and speed ``SPEEDS[(i // 3) % 3]``: the first nine runs
are the 3 x 3 grid, and 30 runs give each configuration ten runs (0 m/s four times, 1 and
2 m/s three times each). A ramp is not exact: each run's ball is placed within +-5 cm of the
nominal point, rolls within +-3 deg of the nominal direction and within +-5 % of the nominal
speed (seeded). A ball at rest lies at the ramp's foot.

The protocol runs on the ``delay`` preset with noisy sensors (``tribots run --scenario lab``),
as the real robot had both.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CONFIGURATIONS",
    "LAB_PRESET",
    "LAB_RUNS",
    "SPEEDS",
    "LabConfiguration",
    "LabRun",
    "lab_runs",
    "state_rows",
]

SPEEDS = (0.0, 1.0, 2.0)
"""The ball speeds off the ramp (m/s)."""

LAB_RUNS = 30
LAB_PRESET = "delay"
PAPER_INTERCEPTS = 10
"""The paper's real robot: intercepts out of LAB_RUNS."""

POSITION_JITTER = 0.05
DIRECTION_JITTER = math.radians(3.0)
SPEED_JITTER = 0.05


@dataclass(frozen=True)
class LabConfiguration:
    name: str
    description: str
    ball: tuple[float, float]
    """Nominal ball position (m, robot at the origin)."""
    direction_deg: float
    """Direction the ramp rolls the ball in (deg, counter-clockwise from +x)."""


_LEFT30 = (2.5 * math.cos(math.radians(30.0)), 2.5 * math.sin(math.radians(30.0)))

CONFIGURATIONS = (
    LabConfiguration("ahead", "2.5 m straight ahead, rolled straight at the robot",
                     (2.5, 0.0), 180.0),
    LabConfiguration("ahead-left", "2.5 m away 30 deg to the left, rolled along -x "
                     "(passes 1.25 m to the left)", _LEFT30, 180.0),
    LabConfiguration("side", "1.5 m ahead and 2 m to the left, rolled across in front "
                     "(along -y)", (1.5, 2.0), -90.0),
)  # fmt: skip


@dataclass(frozen=True)
class LabRun:
    index: int
    configuration: str
    speed: float
    """Nominal speed (m/s); the actual one is ``ball`` (vx, vy)."""
    robot: tuple[float, float, float, float, float, float]
    """x, y, heading, vx, vy, omega."""
    ball: tuple[float, float, float, float]
    """x, y, vx, vy."""

    @property
    def label(self) -> str:
        return f"{self.configuration}, {self.speed:g} m/s"

    def as_dict(self) -> dict:
        return {
            "index": self.index,
            "configuration": self.configuration,
            "speed": self.speed,
            "robot": list(self.robot),
            "ball": list(self.ball),
        }


def lab_runs(n: int = LAB_RUNS, seed: int = 2006) -> list[LabRun]:
    """The protocol's runs (module docstring), ``n`` of them (30 in the paper)."""
    if n < 1:
        raise ValueError(f"the lab protocol needs at least one run, got {n}")
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c = CONFIGURATIONS[i % len(CONFIGURATIONS)]
        v = SPEEDS[(i // len(CONFIGURATIONS)) % len(SPEEDS)]
        dx, dy = rng.uniform(-POSITION_JITTER, POSITION_JITTER, 2)
        dphi = rng.uniform(-DIRECTION_JITTER, DIRECTION_JITTER)
        dv = rng.uniform(-SPEED_JITTER, SPEED_JITTER)
        bx, by = c.ball[0] + dx, c.ball[1] + dy
        phi = math.radians(c.direction_deg) + dphi
        speed = v * (1.0 + dv)
        robot = (0.0, 0.0, math.atan2(by, bx), 0.0, 0.0, 0.0)
        ball = (bx, by, speed * math.cos(phi), speed * math.sin(phi))
        out.append(LabRun(i, c.name, v, robot, ball))
    return out


def state_rows(runs: list[LabRun]) -> np.ndarray:
    """The runs as simulator state rows (for the in-process scorer on the true state)."""
    from tribots.evaluation.sim_server import state_row

    return np.stack([state_row(r.robot, r.ball) for r in runs])
