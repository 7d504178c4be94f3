"""The one tree ticker: what every caller of a behaviour tree does each control cycle.

The runtime controller (``tribots.runtime.controller``) and the offline runner
(``tribots.evaluation.scenario``) both tick their root through a :class:`TreeTicker`, so
that handing the root control, asking it for the command, reading its decision trace, naming
the leaf in control and counting it are written once. The idea is py_trees' ``BehaviourTree``:
a small object around the root that owns the tick, not a behaviour itself.

Usage::

    ticker = TreeTicker(root)
    cmd = ticker.tick(world)        # the root gains control on the first tick
    ticker.leaf, ticker.trace       # who is in control, and why
    ticker.stop()                   # the root loses control (end of episode, reset)
"""

from collections import Counter

from behaviours.base import Behaviour, Trace, finite_command
from behaviours.failures import FailureLog, Raised, share_failures
from tribots.core.types import DriveCommand, WorldState

__all__ = ["FORCED_STOP", "LeafUsage", "TreeTicker"]

FORCED_STOP = "(stop)"
"""The leaf name of a tick where no option was invocable and the root commanded a stop."""


class LeafUsage:
    """Ticks per leaf in control and the switches between leaves (the figures every run
    reports about a tree)."""

    def __init__(self) -> None:
        self.ticks: Counter[str] = Counter()
        """Ticks per leaf in control."""
        self.switches = 0
        """Ticks on which the leaf in control changed."""
        self.last: str | None = None
        """The leaf of the last tick (None before the first)."""

    def count(self, leaf: str) -> None:
        """One tick with ``leaf`` in control."""
        self.ticks[leaf] += 1
        if self.last is not None and leaf != self.last:
            self.switches += 1
        self.last = leaf

    @property
    def total(self) -> int:
        return sum(self.ticks.values())


class TreeTicker:
    """Ticks ``root`` once per control cycle and owns its control: the root gains control on
    the first tick and loses it on :meth:`stop`.

    The root's own hooks are guarded too (:mod:`behaviours.failures`): a root that raises, or
    answers with anything but a finite ``DriveCommand``, commands a stop for that tick.

    Args:
        root: the tree (usually an arbitrator; any behaviour will do)
        failures: where the tree's exceptions are counted (a runner passes one log to the
            tickers of all its episodes); default: a new one
    """

    def __init__(self, root: Behaviour, failures: FailureLog | None = None) -> None:
        self.root = root
        self.failures = failures if failures is not None else FailureLog()
        """Exceptions raised by the tree's behaviours, per behaviour."""
        share_failures(root, self.failures)
        self.usage = LeafUsage()
        """Which leaf was in control, tick by tick."""
        self.trace: Trace | None = None
        """The root's decision trace of the last tick (None for a root that leaves none)."""
        self.leaf: str = FORCED_STOP
        """The leaf in control at the last tick (:data:`FORCED_STOP` before the first)."""
        self.in_control = False
        """The root holds control (ticked since the last :meth:`stop`)."""
        self._last_world: WorldState | None = None

    def tick(self, world: WorldState) -> DriveCommand:
        """The root's command in ``world``; the first tick hands the root control."""
        root = self.root
        if not self.in_control:
            self.failures.call(root.name, "gain_control", root.gain_control, world)
            self.in_control = True
        cmd = self.failures.call(root.name, "command", root.command, world)
        if isinstance(cmd, Raised):  # the root itself raised: no decision this tick
            self.trace, self.leaf, cmd = None, FORCED_STOP, DriveCommand.stop()
        else:
            self.trace = getattr(root, "last_trace", None)
            self.leaf = (self.trace.leaf if self.trace is not None else root.name) or FORCED_STOP
            if not finite_command(cmd):
                cmd = DriveCommand.stop()
        self.usage.count(self.leaf)
        self._last_world = world
        return cmd

    def stop(self, world: WorldState | None = None) -> None:
        """Take control from the root (in ``world``, else the last world ticked); nothing if it
        has none."""
        if not self.in_control:
            return
        self.in_control = False
        w = world if world is not None else self._last_world
        assert w is not None
        self.failures.call(self.root.name, "lose_control", self.root.lose_control, w)
