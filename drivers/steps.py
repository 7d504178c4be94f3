"""Simple deterministic controller steps (frame -> command), for tests, replay and benchmarks.

A *controller step* is any callable ``step(frame: SensorFrame) -> DriveCommand``: the whole
controller of one cycle (world model update plus behaviour tick) as seen from the link.
``tribots drive`` runs one on the link and ``tribots replay`` re-runs one over a log; both
take a factory of one, ``MODULE:FACTORY``, called with no arguments, so a stateful controller
(Kalman filters, an arbitrator) starts fresh each time.
"""

from tribots.core.steering import naive_acceleration
from tribots.core.types import DriveCommand, SensorFrame


class DriveAtBall:
    """The spec's naive strategy on raw frames: full speed at the seen ball, facing it.

    The acceleration is :func:`tribots.core.steering.naive_acceleration` (the very law of the
    ``naive`` baseline) from the odometry's velocity. Brakes when it sees no ball or does not
    know where it is. No state: the same frame always gives the same command.
    """

    def __init__(self, v_max: float = 2.5) -> None:
        self.v_max = v_max

    def __call__(self, frame: SensorFrame) -> DriveCommand:
        if frame.ball is None or frame.robot_pose is None:
            return DriveCommand.stop()
        dx = frame.ball[0] - frame.robot_pose[0]
        dy = frame.ball[1] - frame.robot_pose[1]
        ax, ay = naive_acceleration(dx, dy, frame.odometry[0], frame.odometry[1], self.v_max)
        return DriveCommand(ax, ay, face=frame.ball)


class Smoothed:
    """A step with state: :class:`DriveAtBall` low-pass filtered (for tests that need memory)."""

    def __init__(self, alpha: float = 0.5) -> None:
        self.inner = DriveAtBall()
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
