"""A policy trained outside as a behaviour: ``external_intercept`` plays a ``module:callable``
(from the 5-D observation of ``tribots/Intercept-v0`` to an action index 0..7, see
:mod:`tribots.core.callables`) on the world it is given, each action held ``hold_cycles``
control cycles (6 = 0.24 s, as the environment holds it).

The observation is :func:`tribots.core.mdp.mdp_state` of the world, the function the
environment and training use. Invocation: a ball rolling towards the robot at least
``min_speed`` fast within ``max_angle`` of straight at it, at most ``max_distance`` away;
commitment: the ball still rolls (``release_speed``). With ``gated = false`` it plays wherever
there is a ball (the policy alone, as ``tribots eval --policy module:callable`` scores it).
"""

import math

import numpy as np

from behaviours.base import Behaviour, usable
from behaviours.params import between, count, require
from tribots.core.callables import check_actions, is_callable_spec, load_callable
from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import STATE_DIM, action_acceleration, mdp_state
from tribots.core.types import DriveCommand, WorldState

__all__ = ["ExternalIntercept"]


class ExternalIntercept(Behaviour):
    """Intercept with a ``module:callable`` trained outside (observation -> action 0..7).

    Args:
        policy: ``module:callable``, imported by dotted path
        hold_cycles: control cycles each action is held (6 = 0.24 s, as in the environment)
        min_speed: invocable for a ball rolling at least this fast (m/s) ...
        max_angle: ... within this angle (deg) of straight at the robot ...
        max_distance: ... at most this far away (m; inf: anywhere)
        release_speed: committed while the ball rolls at least this fast (m/s)
        gated: false: invocable wherever there is a ball (the policy alone)
    """

    kind = "external_intercept"

    def __init__(
        self,
        name: str | None = None,
        policy: str = "",
        hold_cycles: int = ACTION_CYCLES,
        min_speed: float = 0.3,
        max_angle: float = 45.0,
        max_distance: float = math.inf,
        release_speed: float = 0.05,
        gated: bool = True,
    ) -> None:
        super().__init__(name)
        require(
            isinstance(policy, str) and is_callable_spec(policy),
            f"policy must be 'module:callable', got {policy!r}",
        )
        self.policy = policy
        self.fn = load_callable(policy)
        self.hold_cycles = count("hold_cycles", hold_cycles, 1)
        self.min_speed = between("min_speed", min_speed, 0.0, math.inf)
        self.max_angle = between("max_angle", max_angle, 0.0, 90.0)
        self.max_distance = between("max_distance", max_distance, 0.0, math.inf)
        self.release_speed = between("release_speed", release_speed, 0.0, math.inf)
        require(
            release_speed <= min_speed,
            f"release_speed ({release_speed}) must be <= min_speed ({min_speed})",
        )
        self.gated = bool(gated)
        self._batch = bool(getattr(self.fn, "batch", False))
        self._u: tuple[float, float] | None = None
        """The direction the ball was last seen rolling in (the frame of a ball at rest)."""
        self._k = 0
        self._acc = (0.0, 0.0)
        self.action = -1
        """The action being held (-1 before the first)."""

    def parameters(self) -> dict[str, object]:
        p = dict(super().parameters())
        p["policy"] = self.policy
        return p

    def _direction(self, world: WorldState) -> tuple[float, float] | None:
        """The ball's direction of motion, kept from every world read: a ball that comes to
        rest keeps the frame it last rolled in (as the environment's state does)."""
        b = world.ball
        s = math.hypot(b.vx, b.vy)
        if s > 0.0 and math.isfinite(s):
            self._u = (b.vx / s, b.vy / s)
        return self._u

    def observation(self, world: WorldState, u: tuple[float, float]) -> np.ndarray:
        """The 5-D observation of ``world`` in the frame of a ball rolling along ``u``."""
        r, b = world.robot, world.ball
        x = np.empty(STATE_DIM)
        mdp_state(b.x - r.x, b.y - r.y, r.vx, r.vy, u[0], u[1], math.hypot(b.vx, b.vy), x)
        return x

    def _check(self, world: WorldState, strict: bool) -> bool:
        why = usable(world)
        if why is None:
            u = self._direction(world)
            s = math.hypot(world.ball.vx, world.ball.vy)
            lim = self.min_speed if strict else self.release_speed
            if u is None:
                why = "ball never seen rolling (no frame for the observation)"
            elif not self.gated:
                return True
            elif s < lim:
                why = f"ball rolls at {s:.2f} m/s (< {lim:g})"
            elif strict:
                x = self.observation(world, u)
                angle = math.degrees(math.atan2(abs(x[1]), -x[0]))
                if x[0] >= 0.0:
                    why = "ball is not rolling towards the robot"
                elif angle > self.max_angle:
                    why = f"ball rolls {angle:.0f} deg off straight at the robot"
                elif (d := math.hypot(x[0], x[1])) > self.max_distance:
                    why = f"ball is {d:.2f} m away (> {self.max_distance:g})"
                else:
                    return True
            else:
                return True
        self.why = why
        return False

    def invocation(self, world: WorldState) -> bool:
        return self._check(world, True)

    def commitment(self, world: WorldState) -> bool:
        return self._check(world, False)

    def gain_control(self, world: WorldState) -> None:
        self._k = 0

    def command(self, world: WorldState) -> DriveCommand:
        if usable(world) is not None:
            return DriveCommand.stop()
        u = self._direction(world)
        if u is None:
            return DriveCommand.stop()
        b = world.ball
        if self._k == 0:
            x = self.observation(world, u)
            out = self.fn(x[None, :]) if self._batch else self.fn(x)
            self.action = int(check_actions(self.policy, out, 1)[0])
            self._acc = action_acceleration(self.action, u[0], u[1])
        self._k = (self._k + 1) % self.hold_cycles
        return DriveCommand(self._acc[0], self._acc[1], face=(b.x, b.y))
