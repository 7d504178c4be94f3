"""The priority arbitrator: a behaviour that chooses among options in priority order.

Each tick (a call of :meth:`PriorityArbitrator.command`), with options ``o_1 .. o_n`` in
priority order and ``c`` the option in control (the steps of
:class:`~behaviours.arbitration.Arbitrator`):

1. if ``c``'s commitment holds and ``c`` is marked non-interruptible, ``c`` keeps control;
2. otherwise the applicable options are the invocable ones, and ``c`` while its commitment
   holds; ``c`` whose commitment failed is not one of them (it hands over in the same tick);
3. in priority order, the first applicable option whose command passes verification takes
   control: an option above a committed ``c`` interrupts it, else ``c`` keeps control;
4. options flagged ``fallback`` are tried only when nothing else passed;
5. if none passes, the arbitrator commands a stop and no option is in control.

Options below the one chosen are not asked anything. On a switch the new option's
``gain_control`` is called before its ``command``, and the old one's ``lose_control`` once
the new one passed: once each. An arbitrator is a behaviour, so arbitrators nest: it is
invocable when one of its options is, committed while its option in control is committed or
another option is invocable (and not committed with no option in control), and when it
loses control itself it takes control from its option. Each tick leaves a
:class:`~behaviours.base.Trace` in ``last_trace``: the option chosen, why, for each option
passed over, why, and what the verifier said.

Ticking a tree is the job of :class:`behaviours.ticker.TreeTicker` (the control loop and the
scenario runner both use it)::

    ticker = TreeTicker(root)
    cmd = ticker.tick(world)       # decide and command
    ticker.trace.lines()           # why

A command that is not a finite ``DriveCommand`` within the link's limit is rejected by the
default verifier (:mod:`behaviours.verification`), and the next option is tried, so a faulty
option cannot send NaN to the drive; an option that raises is a failed check
(:mod:`behaviours.failures`).
"""

from collections.abc import Iterator

from behaviours.arbitration import Arbitrator, Option, Tick
from tribots.core.types import WorldState

__all__ = ["Option", "PriorityArbitrator"]


class PriorityArbitrator(Arbitrator):
    """Options in priority order (first = highest); see the module docstring for the rule.

    Args:
        name: the arbitrator's name in the tree
        options: behaviours (or :class:`Option` with flags), highest priority first
        verifier: ``module:callable`` checking each command (None: the parent's, or the
            default)
    """

    kind = "priority"

    def order(self, applicable: Iterator[int], world: WorldState, tick: Tick) -> Iterator[int]:
        # already in priority order; asked one at a time, so those below the chosen one are
        # not asked at all
        return applicable

    def kept_reason(self, i: int, cur: int) -> str:
        cname = self.options[cur].behaviour.name
        return f"{cname} is non-interruptible" if i < cur else f"below {cname}"

    def choice_reason(self, chosen: int, tick: Tick) -> str:
        prev = tick.prev
        if tick.committed and prev is not None:
            if chosen == prev:
                return "commitment holds"
            if chosen < prev:
                return f"invocable, and above {self.options[prev].behaviour.name}"
        return "first invocable"

    def unchosen_reason(self, i: int, chosen: int, tick: Tick) -> str:
        top = self.options[chosen].behaviour.name
        if i == tick.prev and tick.committed:
            return f"interrupted by {top}"
        return f"below {top}"
