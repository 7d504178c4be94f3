"""The priority arbitrator: a behaviour that chooses among options in priority order.

Each tick (a call of :meth:`PriorityArbitrator.command`), with options ``o_1 .. o_n`` in
priority order and ``c`` the option in control:

1. if ``c``'s commitment holds, ``c`` keeps control -- unless an option above it is invocable
   and ``c`` is not marked non-interruptible, in which case the first such option takes over;
2. otherwise (no option in control, or ``c``'s commitment failed) the first invocable option
   other than ``c`` takes control;
3. if there is none, the arbitrator commands a stop and no option is in control.

On a switch the old option's ``lose_control`` and the new one's ``gain_control`` are called,
once each, before the new option's ``command``. An arbitrator is a behaviour, so arbitrators
nest: it is invocable when one of its options is, committed while its option in control is
committed or another option is invocable, and when it loses control itself it takes control
from its option. Each tick leaves a :class:`~behaviours.base.Trace` in ``last_trace``: the
option chosen, why, and for each option passed over, why.

Ticking a tree is the job of :class:`behaviours.ticker.TreeTicker` (the control loop and the
scenario runner both use it)::

    ticker = TreeTicker(root)
    cmd = ticker.tick(world)       # decide and command
    ticker.trace.lines()           # why

A command that is not a finite ``DriveCommand`` is replaced by a stop (and the trace says so),
so a faulty option cannot send NaN to the drive.
"""

from collections.abc import Sequence
from dataclasses import dataclass

from behaviours.base import Behaviour, Passed, Trace, finite_command
from tribots.core.types import DriveCommand, WorldState

__all__ = ["Option", "PriorityArbitrator"]


@dataclass(frozen=True, slots=True)
class Option:
    """A behaviour in an arbitrator's priority list, with its flags there."""

    behaviour: Behaviour
    non_interruptible: bool = False
    """Once in control, keep it while its commitment holds, whatever becomes invocable above."""


def _why(b: Behaviour, default: str) -> str:
    return b.why or default


class PriorityArbitrator(Behaviour):
    """Options in priority order (first = highest); see the module docstring for the rule.

    Args:
        name: the arbitrator's name in the tree
        options: behaviours (or :class:`Option` with flags), highest priority first
    """

    kind = "priority"

    def __init__(self, name: str | None = None, options: Sequence[Behaviour | Option] = ()) -> None:
        super().__init__(name)
        self.options: list[Option] = []
        self._option_names: set[str] = set()
        self.current: int | None = None
        """Index of the option in control, or None."""
        self.last_trace: Trace | None = None
        for o in options:
            if isinstance(o, Option):
                self.add(o.behaviour, o.non_interruptible)
            else:
                self.add(o)

    def add(self, behaviour: Behaviour, non_interruptible: bool = False) -> "PriorityArbitrator":
        """Append an option at the lowest priority so far; returns the arbitrator."""
        if not isinstance(behaviour, Behaviour):
            raise TypeError(f"options must be behaviours, got {type(behaviour).__name__}")
        # a behaviour has one place: it has no parent yet and is not above this arbitrator
        # (checked up the parent chain, so that building a tree stays linear in its size)
        ancestor: Behaviour | None = self
        while ancestor is not None and ancestor is not behaviour:
            ancestor = ancestor._parent
        if ancestor is behaviour or behaviour._parent is not None:
            raise ValueError(f"{behaviour.name!r} is already in the tree of {self.name!r}")
        if behaviour.name in self._option_names:
            raise ValueError(f"{self.name!r} already has an option named {behaviour.name!r}")
        self.options.append(Option(behaviour, bool(non_interruptible)))
        self._option_names.add(behaviour.name)
        behaviour._parent = self
        return self

    def children(self) -> tuple[Behaviour, ...]:
        return tuple(o.behaviour for o in self.options)

    @property
    def active(self) -> Behaviour | None:
        """The option in control, or None."""
        return None if self.current is None else self.options[self.current].behaviour

    # -- the contract ------------------------------------------------------------------------

    def invocation(self, world: WorldState) -> bool:
        for o in self.options:
            if o.behaviour.invocation(world):
                return True
        self.why = "no option invocable"
        return False

    def commitment(self, world: WorldState) -> bool:
        if self.current is not None and self.options[self.current].behaviour.commitment(world):
            return True
        for i, o in enumerate(self.options):
            if i != self.current and o.behaviour.invocation(world):
                return True
        self.why = "no option committed or invocable"
        return False

    def gain_control(self, world: WorldState) -> None:
        self.current = None

    def lose_control(self, world: WorldState) -> None:
        if self.current is not None:
            b = self.options[self.current].behaviour
            self.current = None
            b.lose_control(world)

    def command(self, world: WorldState) -> DriveCommand:
        opts = self.options
        prev = self.current
        passed: list[Passed] = []
        chosen: int | None = None
        event = reason = lost = ""
        search = True
        if prev is not None:
            cur = opts[prev]
            cname = cur.behaviour.name
            if cur.behaviour.commitment(world):
                search = False
                if cur.non_interruptible:
                    why = f"{cname} is non-interruptible"
                    passed.extend(Passed(o.behaviour.name, why) for o in opts[:prev])
                else:
                    for i in range(prev):
                        b = opts[i].behaviour
                        if b.invocation(world):
                            chosen = i
                            event = "switched"
                            reason = f"invocable, and above {cname}"
                            break
                        passed.append(Passed(b.name, _why(b, "not invocable")))
                if chosen is None:
                    chosen = prev
                    event = "kept"
                    reason = "commitment holds" + (
                        " (non-interruptible)" if cur.non_interruptible else ""
                    )
            else:
                lost = _why(cur.behaviour, "commitment failed")
        if search:
            for i, o in enumerate(opts):
                b = o.behaviour
                if i == prev:
                    passed.append(Passed(b.name, f"commitment failed: {lost}"))
                    continue
                if b.invocation(world):
                    chosen = i
                    event = "started" if prev is None else "switched"
                    reason = "first invocable"
                    break
                passed.append(Passed(b.name, _why(b, "not invocable")))
        if chosen is not None:
            top = opts[chosen].behaviour.name
            for i in range(chosen + 1, len(opts)):
                if i == prev:
                    why = f"commitment failed: {lost}" if search else f"interrupted by {top}"
                    passed.append(Passed(opts[i].behaviour.name, why))
                    continue
                passed.append(Passed(opts[i].behaviour.name, f"below {top}"))
        # hand over control: exactly one lose and one gain per switch
        if chosen != prev:
            self.current = chosen
            if prev is not None:
                opts[prev].behaviour.lose_control(world)
            if chosen is not None:
                opts[chosen].behaviour.gain_control(world)
        if chosen is None:
            self.last_trace = Trace(
                self.name,
                world.t,
                None,
                "none",
                "no option invocable: stop",
                opts[prev].behaviour.name if prev is not None else None,
                passed,
            )
            return DriveCommand.stop()
        b = opts[chosen].behaviour
        cmd = b.command(world)
        if not finite_command(cmd):
            reason += f"; its command {cmd!r} is not a finite DriveCommand: stop"
            cmd = DriveCommand.stop()
        self.last_trace = Trace(
            self.name,
            world.t,
            b.name,
            event,
            reason,
            opts[prev].behaviour.name if prev is not None else None,
            passed,
            getattr(b, "last_trace", None),
        )
        return cmd

    def parameters(self) -> dict[str, object]:
        return {}
