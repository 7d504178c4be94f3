"""Cost estimators for the cost arbitrator (:mod:`behaviours.cost_arbitrator`), to name in a
tree file (``cost = "behaviours.costs:effort"``). An estimator is ``(command, world, active)
-> float``: the price of the option's command of this tick, lower is better; ``active`` says
whether the option is in control now (an estimator may favour staying)."""

import math

from tribots.core.constants import A_MAX
from tribots.core.types import DriveCommand, WorldState

__all__ = ["effort"]


def effort(command: DriveCommand, world: WorldState, active: bool) -> float:
    """The drive's effort the command asks for: its acceleration over ``A_MAX``, at most 1
    (what the drive clips to); a brake costs what stopping from the robot's speed within a
    cycle would, at most 1 too. Among options that all reach the ball, the gentlest wins."""
    if command.brake:
        r = world.robot
        return 1.0 if math.hypot(r.vx, r.vy) > 0 else 0.0
    return min(math.hypot(command.ax, command.ay) / A_MAX, 1.0)
