"""Simple deterministic controller steps (frame -> command), for tests, replay and benchmarks.

A *controller step* is any callable ``step(frame: SensorFrame) -> DriveCommand``: the whole
controller of one cycle (world model update plus behaviour tick) as seen from the link.
``tribots replay`` takes a factory of one, ``MODULE:FACTORY``, called with no arguments, so a
stateful controller (Kalman filters, an arbitrator) starts fresh for each replay.
"""

import math

from drivers.protocol import CYCLE_S
from tribots.core.types import DriveCommand, SensorFrame


class ChaseBall:
    """The naive strategy on raw frames: full speed at the ball, facing it.

    Desired velocity ``v_max`` towards the seen ball; acceleration ``(v_des - v) / cycle``
    from the odometry, clipped to ``a_max``. Brakes when it sees no ball or does not know
    where it is. No state: the same frame always gives the same command.
    """

    def __init__(self, v_max: float = 2.5, a_max: float = 4.0, cycle_s: float = CYCLE_S) -> None:
        self.v_max, self.a_max, self.cycle_s = v_max, a_max, cycle_s

    def __call__(self, frame: SensorFrame) -> DriveCommand:
        if frame.ball is None or frame.robot_pose is None:
            return DriveCommand.stop()
        dx = frame.ball[0] - frame.robot_pose[0]
        dy = frame.ball[1] - frame.robot_pose[1]
        d = math.hypot(dx, dy)
        if d < 1e-9:
            return DriveCommand.stop()
        vx, vy = frame.odometry[0], frame.odometry[1]
        ax = (self.v_max * dx / d - vx) / self.cycle_s
        ay = (self.v_max * dy / d - vy) / self.cycle_s
        n = math.hypot(ax, ay)
        if n > self.a_max:
            ax, ay = ax * self.a_max / n, ay * self.a_max / n
        return DriveCommand(ax, ay, face=frame.ball)


class Smoothed:
    """A step with state: ``ChaseBall`` low-pass filtered (for tests that need memory)."""

    def __init__(self, alpha: float = 0.5) -> None:
        self.inner = ChaseBall()
        self.alpha = alpha
        self.a = (0.0, 0.0)

    def __call__(self, frame: SensorFrame) -> DriveCommand:
        c = self.inner(frame)
        if c.brake:
            self.a = (0.0, 0.0)
            return c
        k = self.alpha
        self.a = (k * c.ax + (1 - k) * self.a[0], k * c.ay + (1 - k) * self.a[1])
        return DriveCommand(self.a[0], self.a[1], face=c.face)


class Hold:
    """Always zero acceleration: the robot keeps its velocity."""

    def __call__(self, frame: SensorFrame) -> DriveCommand:
        return DriveCommand(0.0, 0.0)
