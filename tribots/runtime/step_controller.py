"""A controller step (``frame -> DriveCommand``) as the control loop's controller.

Tests, field checks and ``tribots replay`` describe a controller as one callable per frame
(``drivers.steps``, or anyone's ``MODULE:FACTORY``). :class:`StepController` lets such a step
run in :class:`tribots.runtime.loop.ControlLoop`, the only loop: the loop keeps the clock, the
stale-link brake and the timing; the step only decides.
"""

import math
from collections.abc import Callable

from tribots.core.types import BallState, DriveCommand, RobotState, SensorFrame, WorldState

Step = Callable[[SensorFrame], DriveCommand]


def raw_world(frame: SensorFrame) -> WorldState:
    """The frame as it is, as a world state: no filtering, no prediction (NaN where the
    robot's pose was not seen, no ball where the ball was not)."""
    x, y, heading = frame.robot_pose if frame.robot_pose is not None else (math.nan,) * 3
    vx, vy, omega = frame.odometry
    ball = None if frame.ball is None else BallState(frame.ball[0], frame.ball[1], 0.0, 0.0)
    return WorldState(
        t=frame.t,
        robot=RobotState(x, y, heading, vx, vy, omega),
        ball=ball,
        stale=frame.motors_stopped,
        info={"raw_frame": True},
    )


class StepController:
    """The loop's :class:`~tribots.runtime.loop.Controller` around a step: ``update`` keeps
    the frame, ``decide`` hands it to the step. A step with a ``reset()`` method is reset
    when the loop starts a new episode (as ``tribots replay`` resets it)."""

    leaf = "step"

    def __init__(self, step: Step) -> None:
        self.step = step
        self._frame: SensorFrame | None = None

    def update(self, frame: SensorFrame) -> WorldState:
        self._frame = frame
        return raw_world(frame)

    def decide(self, world: WorldState) -> DriveCommand:
        assert self._frame is not None, "decide before update"
        return self.step(self._frame)

    def issued(self, cmd: DriveCommand, world: WorldState) -> None:
        """A step keeps no log of what was sent."""

    def reset(self) -> None:
        reset = getattr(self.step, "reset", None)
        if callable(reset):
            reset()

    def prepare(self) -> None:
        """Nothing to prepare between cycles."""
