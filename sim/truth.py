"""The simulator's true state as the messages the controller uses, to set beside estimates.

A scenario runner can hand a behaviour ``world_state_from_row(ep.state, t)`` (the truth) or
the world model's estimate, and compare the two; both are ``WorldState``.
"""

import numpy as np

from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, OMEGA, RVX, RVY, RX, RY
from tribots.core.types import BallState, RobotState, WorldState


def world_state_from_row(row: np.ndarray, t: float) -> WorldState:
    """The true world of state ``row`` at time ``t``: exact, so no covariances, never stale."""
    robot = RobotState(
        float(row[RX]),
        float(row[RY]),
        float(row[HEADING]),
        float(row[RVX]),
        float(row[RVY]),
        float(row[OMEGA]),
    )
    s = float(row[BSPEED])
    ball = BallState(float(row[BX]), float(row[BY]), float(row[BUX]) * s, float(row[BUY]) * s)
    return WorldState(t=float(t), robot=robot, ball=ball, info={"truth": True})
