"""The cost arbitrator: the cheapest applicable option takes control (after the peer's
``CostArbitrator``, KIT-MRT/arbitration_graphs).

Each option has a cost estimator: a number, or a callable ``(command, world, active) ->
float`` that prices the option's command of this tick (``active``: the option is in control
now), or ``module:callable`` naming one (what a tree file gives). The steps are the
:class:`~behaviours.arbitration.Arbitrator`'s:

1. the option in control keeps control while it is committed (its command passing
   verification), unless it is flagged ``interruptible``; a failed commitment hands over in
   the same tick;
2. the applicable options (invocable, or in control and committed) are each given control
   and asked for their command, which is verified and priced; an option whose command is
   rejected, whose estimator raises or prices it NaN, is passed over;
3. the cheapest takes control (ties: the first in the list), using the command it gave;
   the others lose control again at the end of the tick. An option not in control pays its
   ``activation_cost`` on top (switching must pay off by that much);
4. ``fallback`` options are not priced: tried, in list order, only when no other passed.

Unlike the peer, an option that is priced and chosen is given control once, not given it,
taken away and given it again (the peer's own test notes it should be so).
"""

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from behaviours.arbitration import Arbitrator, Option, Tick
from behaviours.base import Behaviour
from behaviours.failures import Raised
from behaviours.params import nonnegative
from tribots.core.callables import ExternalPolicyError, load_callable
from tribots.core.types import DriveCommand, WorldState

__all__ = ["CostArbitrator", "CostEstimator", "load_cost"]

CostEstimator = Callable[[DriveCommand, WorldState, bool], float]


def load_cost(spec: object, behaviour: Behaviour) -> float | CostEstimator:
    """The cost estimator ``spec`` names: a number >= 0 as is, a callable as is,
    ``module:callable`` loaded; None: the behaviour's own ``estimate_cost`` method."""
    if spec is None:
        own = getattr(behaviour, "estimate_cost", None)
        if callable(own):
            return own
        raise ValueError(
            f"{behaviour.name!r} needs a cost: a number, or 'module:callable' "
            f"(command, world, active) -> float, or an estimate_cost method"
        )
    if isinstance(spec, bool):
        raise ValueError(f"cost of {behaviour.name!r} must be a number or a callable, got {spec!r}")
    if isinstance(spec, int | float):
        return nonnegative(f"cost of {behaviour.name!r}", spec)
    if callable(spec):
        return spec  # type: ignore[return-value]
    if isinstance(spec, str) and spec:
        try:
            return load_callable(spec)
        except ExternalPolicyError as e:
            msg = str(e).removeprefix("policy ")
            raise ValueError(f"cost estimator {msg}") from None
    raise ValueError(f"cost of {behaviour.name!r} must be a number or 'module:callable'")


class CostArbitrator(Arbitrator):
    """Options priced each tick; the cheapest applicable one takes control (module docstring).

    Args:
        name: the arbitrator's name in the tree
        options: behaviours (each needs a cost: pass :class:`Option` with ``cost``)
        verifier: ``module:callable`` checking each command (None: the parent's, or the
            default)
    """

    kind = "cost"

    OPTION_FLAGS: dict[str, Any] = {
        **Arbitrator.OPTION_FLAGS,
        "cost": (float, str),
        "activation_cost": float,
        "interruptible": bool,
    }

    def __init__(
        self,
        name: str | None = None,
        options: Sequence[Behaviour | Option] = (),
        verifier: str | None = None,
    ) -> None:
        self._estimators: list[float | CostEstimator] = []
        super().__init__(name, options, verifier)

    def _check_option(self, o: Option) -> Option:
        nonnegative(f"activation_cost of {o.behaviour.name!r}", o.activation_cost)
        self._estimators.append(load_cost(o.cost, o.behaviour))
        return o

    def keeps(self, option: Option) -> bool:
        return not option.interruptible

    def _price(self, i: int, cmd: DriveCommand, world: WorldState) -> float | str:
        """Option ``i``'s cost of ``cmd``, or why it has none (raised, not a number)."""
        est = self._estimators[i]
        active = i == self.current
        if isinstance(est, float):
            cost: Any = est
        else:
            cost = self._call(i, "cost", world, est, cmd, world, active)
            if isinstance(cost, Raised):
                return f"cost estimator {cost.reason}"
        if isinstance(cost, bool) or not isinstance(cost, int | float) or math.isnan(cost):
            return f"cost estimator gave {cost!r}, not a number"
        if not active:
            cost += self.options[i].activation_cost
        return float(cost)

    def order(self, applicable: Iterator[int], world: WorldState, tick: Tick) -> Iterable[int]:
        priced: list[tuple[float, int]] = []
        fallbacks: list[int] = []
        for i in applicable:
            if self.options[i].fallback:
                fallbacks.append(i)
                continue
            cmd = self._ask(i, world, tick)
            if cmd is None:
                continue
            cost = self._price(i, cmd, world)
            if isinstance(cost, str):
                tick.held.pop(i, None)
                self._failed(i, tick, cost)
                self._let_go(i, world)
                continue
            tick.notes[i] = f"cost {cost:.3g}"
            priced.append((cost, i))
        priced.sort(key=lambda ci: ci[0])  # stable: ties in list order
        return [i for _, i in priced] + fallbacks

    def kept_reason(self, i: int, cur: int) -> str:
        return f"{self.options[cur].behaviour.name} is in control and committed (not priced)"

    def choice_reason(self, chosen: int, tick: Tick) -> str:
        return f"cheapest applicable ({tick.notes.get(chosen, 'cost ?')})"

    def unchosen_reason(self, i: int, chosen: int, tick: Tick) -> str:
        note = tick.notes.get(i)
        top = self.options[chosen].behaviour.name
        if note is None:
            return "not applicable"
        return f"{note}, dearer than {top} ({tick.notes.get(chosen, '?')})"
