"""Test doubles for behaviour and tree authors, shipped with the package (as py_trees ships
its scripted behaviours): world states built in one line, and a behaviour scripted from
outside that counts what the tree did to it.

    from behaviours.testing import Scripted, rolling_at_robot
    a = Scripted("a", tag=1.0, inv=True)
    root = PriorityArbitrator("root", [a, Stop()])
    TreeTicker(root).tick(rolling_at_robot())
    assert a.gains == 1 and a.commands == 1
"""

import math

from behaviours.base import Behaviour
from tribots.core.types import BallState, DriveCommand, RobotState, WorldState

__all__ = ["FAULTS", "HOOKS", "BadCommand", "Raising", "Scripted", "rolling_at_robot", "world"]

HOOKS = ("invocation", "commitment", "command", "gain_control", "lose_control")
"""The hooks an arbitrator calls on a behaviour (what :class:`Raising` can break)."""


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


def rolling_at_robot(d: float = 2.0, speed: float = 1.5, angle_deg: float = 0.0) -> WorldState:
    """Robot at rest at the origin facing +x; ball at (d, 0) rolling at ``speed`` towards it,
    ``angle_deg`` off straight."""
    a = math.radians(angle_deg)
    return world(ball=(d, 0.0, -speed * math.cos(a), speed * math.sin(a)))


class Scripted(Behaviour):
    """A behaviour whose invocation and commitment are set from outside; it counts its hooks
    and the commands asked of it, and commands an acceleration that names it (``ax = tag``).

    Args:
        name: its name in the tree
        tag: the acceleration ``ax`` it commands
        inv: invocation answer
        com: commitment answer (None: the same as ``inv``)
    """

    kind = "scripted"

    def __init__(
        self, name: str, tag: float = 0.0, inv: bool = False, com: bool | None = None
    ) -> None:
        super().__init__(name)
        self.tag = tag
        self.inv = inv
        self.com = com
        self.gains = 0
        self.losses = 0
        self.commands = 0
        self.events: list[str] = []
        """``gain`` and ``lose``, in the order they were called."""

    def set(self, inv: bool, com: bool | None = None) -> "Scripted":
        """New invocation and commitment answers; returns the behaviour."""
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

    def command(self, world: WorldState) -> DriveCommand:
        self.commands += 1
        return DriveCommand(self.tag, 0.0)

    @property
    def in_control(self) -> bool:
        """Gained control more recently than it lost it."""
        return self.gains - self.losses == 1


class Raising(Scripted):
    """A :class:`Scripted` behaviour that raises in one hook (a plug-in's bug), to test that a
    tree goes on without it; ``calls`` counts the calls of that hook.

    Args:
        name: its name in the tree
        hook: the hook that raises, one of :data:`HOOKS`
        tag: the acceleration ``ax`` it commands when it does not raise
        inv: invocation answer (when ``hook`` is not ``invocation``)
        com: commitment answer (None: the same as ``inv``)
        exc: the exception raised (a class or an instance)
    """

    kind = "raising"

    def __init__(
        self,
        name: str,
        hook: str = "command",
        tag: float = 0.0,
        inv: bool = True,
        com: bool | None = None,
        exc: type[Exception] | Exception = ValueError,
    ) -> None:
        if hook not in HOOKS:
            raise ValueError(f"hook must be one of {', '.join(HOOKS)}, got {hook!r}")
        super().__init__(name, tag, inv, com)
        self.hook = hook
        self.exc = exc
        self.calls = 0
        self.armed = True
        """Raise (False: behave as the Scripted it is)."""

    def _maybe_raise(self, hook: str) -> None:
        if hook == self.hook:
            self.calls += 1
            if self.armed:
                e = self.exc
                raise e if isinstance(e, Exception) else e(f"{self.name} broke in {hook}")

    def invocation(self, world: WorldState) -> bool:
        self._maybe_raise("invocation")
        return super().invocation(world)

    def commitment(self, world: WorldState) -> bool:
        self._maybe_raise("commitment")
        return super().commitment(world)

    def command(self, world: WorldState) -> DriveCommand:
        self._maybe_raise("command")
        return super().command(world)

    def gain_control(self, world: WorldState) -> None:
        super().gain_control(world)
        self._maybe_raise("gain_control")

    def lose_control(self, world: WorldState) -> None:
        super().lose_control(world)
        self._maybe_raise("lose_control")


FAULTS = {
    "nan": DriveCommand(math.nan, 0.0),
    "inf": DriveCommand(0.0, -math.inf),
    "huge": DriveCommand(1e6, 0.0),
    "face_nan": DriveCommand(1.0, 0.0, face=(math.nan, 0.0)),
    "face_short": DriveCommand(1.0, 0.0, face=(1.0,)),  # type: ignore[arg-type]
    "not_numbers": DriveCommand("1", 0.0),  # type: ignore[arg-type]
    "not_a_command": None,
}
"""What :class:`BadCommand` commands, by name."""


class BadCommand(Scripted):
    """A :class:`Scripted` behaviour whose command is wrong (a plug-in's bug that does not
    raise), to test that the verifier hands over to the next option.

    Args:
        name: its name in the tree
        fault: one of :data:`FAULTS` (``nan``, ``inf``, ``huge``, ``face_nan``,
            ``face_short``, ``not_numbers``, ``not_a_command``)
        inv: invocation answer
        com: commitment answer (None: the same as ``inv``)
    """

    kind = "bad_command"

    def __init__(self, name: str, fault: str = "nan", inv: bool = True, com: bool | None = None):
        if fault not in FAULTS:
            raise ValueError(f"fault must be one of {', '.join(FAULTS)}, got {fault!r}")
        super().__init__(name, 0.0, inv, com)
        self.fault = fault

    def command(self, world: WorldState) -> DriveCommand:
        super().command(world)
        return FAULTS[self.fault]  # type: ignore[return-value]
