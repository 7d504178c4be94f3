"""The simulator's presets: the working areas and delays of the paper's three experiments.

With a preset's defaults the simulator computes exactly the reference model of
``SPEC-intercept.md``; every success rate the project reports names its preset.
"""

import math
from dataclasses import dataclass

DEFAULT_TEST_SEED = 2006
"""Seed of the standard test set (the year the paper's team became world champion)."""


@dataclass(frozen=True)
class Preset:
    """A working area, a robot speed limit and the delays of the control loop."""

    name: str
    r_max: float
    """Largest initial ball distance from the robot centre (m)."""
    half_angle: float
    """Half the opening of the wedge the ball starts in (rad)."""
    vb_max: float
    """Largest initial ball speed (m/s)."""
    v_max: float
    """Robot speed limit, also the largest initial robot speed (m/s)."""
    command_delay_cycles: int = 0
    """Control cycles between issuing a command and its taking effect."""
    observation_delay_cycles: int = 0
    """Age of what a controller sees, in control cycles."""
    max_time: float = 3.0
    """Length of a scored episode (s)."""
    r_min: float = 0.5
    """Smallest initial ball distance (m)."""
    ball_dir_spread: float = math.radians(30.0)
    """Largest deviation of the ball's direction from straight at the robot (rad)."""
    ball_speed_min: float = 0.1

    @property
    def max_steps(self) -> int:
        """Physics steps in a scored episode."""
        return round(self.max_time / 0.01)


PRESETS: dict[str, Preset] = {
    "grid": Preset("grid", r_max=1.5, half_angle=math.radians(30.0), vb_max=0.5, v_max=1.0),
    "lattice": Preset("lattice", r_max=5.0, half_angle=math.radians(45.0), vb_max=3.5, v_max=2.5),
    "delay": Preset(
        "delay",
        r_max=5.0,
        half_angle=math.radians(45.0),
        vb_max=3.5,
        v_max=2.5,
        command_delay_cycles=3,
        observation_delay_cycles=1,
    ),
}


def get_preset(name: str) -> Preset:
    """Look a preset up by name, with an error that lists the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        known = ", ".join(sorted(PRESETS))
        raise ValueError(f"unknown preset {name!r}; known presets: {known}") from None
