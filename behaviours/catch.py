"""``catch`` as a behaviour: the planner of :mod:`tribots.core.steering` on the world given.

The baseline the learned policy is measured against, and the tree's fall-back for balls
rolling at the robot. The behaviour decides on the world it is given: with delays, the world
model (or the offline runner's world source) has already predicted the state to the moment
the command takes effect, as the batch policy ``catch`` does through
:mod:`tribots.core.latency`.
"""

import math

import numpy as np

from behaviours.base import Behaviour, usable
from behaviours.handcoded import DEFAULT_V_MAX, ball_angle
from behaviours.params import between, degrees, positive, require
from tribots.core.state import (
    BSPEED,
    BUX,
    BUY,
    BX,
    BY,
    HEADING,
    OMEGA,
    RVX,
    RVY,
    RX,
    RY,
    STATE_SIZE,
)
from tribots.core.steering import catch_kernel
from tribots.core.types import DriveCommand, WorldState

__all__ = ["CatchIntercept"]


class CatchIntercept(Behaviour):
    """The ``catch`` controller (:func:`tribots.core.steering.catch_kernel`) as a behaviour.

    The kernel plans a rendezvous of the front face with the ball, replanned every cycle, on
    the world state as given (predicted to command time by whoever supplies it).

    Args:
        max_angle: invocable when the ball rolls within this angle (deg) of straight at the
            robot; 180 (default): any ball, moving or still
        release_margin: the commitment allows this many degrees more ...
        slow_speed: ... and holds for any ball slower than this (m/s): a ball that comes to
            rest is still catch's to take (the planner handles a ball at rest)
        max_distance: invocable only for a ball closer than this (m, centre to centre; inf:
            anywhere): catch as the finisher of another option's approach ...
        release_distance: ... and committed while the ball is closer than ``max_distance``
            plus this (m)
        v_max: robot speed limit (m/s)
        horizon: latest meeting time the planner considers (s)
    """

    kind = "catch"

    def __init__(
        self,
        name: str | None = None,
        max_angle: float = 180.0,
        release_margin: float = 20.0,
        slow_speed: float = 0.2,
        max_distance: float = math.inf,
        release_distance: float = 0.2,
        v_max: float = DEFAULT_V_MAX,
        horizon: float = 3.0,
    ) -> None:
        super().__init__(name)
        self.max_angle = degrees("max_angle", max_angle)
        self.release_margin = degrees("release_margin", release_margin)
        self.slow_speed = float(slow_speed)
        self.max_distance = between("max_distance", max_distance, 0.0, math.inf)
        self.release_distance = between("release_distance", release_distance, 0.0, 10.0)
        require(self.slow_speed >= 0.0, f"slow_speed must be >= 0, got {slow_speed!r}")
        self.v_max = positive("v_max", v_max)
        self.horizon = positive("horizon", horizon)
        self._obs = np.zeros((1, STATE_SIZE))
        self._active = np.ones(1, dtype=np.bool_)
        self._out = np.zeros((1, 2))
        # load the kernel now (a row that is not active), not on the first tick
        self._active[0] = False
        catch_kernel(self._obs, self._active, self.v_max, self.horizon, self._out)
        self._active[0] = True

    def _ok(self, world: WorldState, max_angle: float, slow: float) -> bool:
        why = usable(world)
        if why is None:
            if max_angle >= 180.0:
                return True
            _, s, a = ball_angle(world)
            if s < slow:
                return True
            if s <= 1e-3:
                why = "ball is not rolling"
            elif a > max_angle:
                why = f"ball rolls {a:.0f} deg off straight at the robot (> {max_angle:g})"
            else:
                return True
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._ok(world, self.max_angle, 0.0) and self._near(world, self.max_distance)

    def commitment(self, world: WorldState) -> bool:
        return self._ok(world, self.max_angle + self.release_margin, self.slow_speed) and (
            self._near(world, self.max_distance + self.release_distance)
        )

    def _near(self, world: WorldState, limit: float) -> bool:
        if limit == math.inf:
            return True
        r, b = world.robot, world.ball
        d = math.hypot(b.x - r.x, b.y - r.y)
        if d < limit:
            return True
        self.why = f"ball is {d:.2f} m away (>= {limit:g})"
        return False

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        r = world.robot
        b = world.ball
        row = self._obs[0]
        row[RX] = r.x
        row[RY] = r.y
        row[RVX] = r.vx
        row[RVY] = r.vy
        row[HEADING] = r.heading
        row[OMEGA] = r.omega
        row[BX] = b.x
        row[BY] = b.y
        s = math.hypot(b.vx, b.vy)
        row[BUX] = b.vx / s if s > 0.0 else 0.0
        row[BUY] = b.vy / s if s > 0.0 else 0.0
        row[BSPEED] = s
        catch_kernel(self._obs, self._active, self.v_max, self.horizon, self._out)
        return DriveCommand(float(self._out[0, 0]), float(self._out[0, 1]), face=(b.x, b.y))
