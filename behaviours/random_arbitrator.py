"""The random arbitrator: an applicable option drawn by weight (after the peer's
``RandomArbitrator``, KIT-MRT/arbitration_graphs), from a seeded generator so that a run
is repeatable.

Each option has a ``weight`` (default 1, >= 0). The steps are the
:class:`~behaviours.arbitration.Arbitrator`'s: the option in control keeps control while it is
committed, unless it is flagged ``interruptible``; otherwise the applicable options are
put in a weighted random order (a draw without replacement: the first with probability
``weight / sum of weights``, and so on) and the first whose command passes verification
takes control. Options of weight 0 come last, in list order; ``fallback`` options are tried
only when no other passed. The generator is the arbitrator's own (``seed``), drawn from
only when there are at least two options to order, so one tree's draws do not depend on
another's.
"""

import random
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

from behaviours.arbitration import Arbitrator, Option, Tick
from behaviours.base import Behaviour
from behaviours.params import nonnegative
from tribots.core.types import WorldState

__all__ = ["RandomArbitrator"]


class RandomArbitrator(Arbitrator):
    """Options drawn by weight each tick an option is to be chosen (module docstring).

    Args:
        name: the arbitrator's name in the tree
        options: behaviours (or :class:`Option` with ``weight``)
        seed: the seed of the arbitrator's random generator (the same seed, the same draws)
        verifier: ``module:callable`` checking each command (None: the parent's, or the
            default)
    """

    kind = "random"

    OPTION_FLAGS: dict[str, Any] = {
        **Arbitrator.OPTION_FLAGS,
        "weight": float,
        "interruptible": bool,
    }

    def __init__(
        self,
        name: str | None = None,
        options: Sequence[Behaviour | Option] = (),
        seed: int = 0,
        verifier: str | None = None,
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        self.seed = seed
        self.rng = random.Random(seed)
        super().__init__(name, options, verifier)

    def _check_option(self, o: Option) -> Option:
        nonnegative(f"weight of {o.behaviour.name!r}", o.weight)
        return o

    def keeps(self, option: Option) -> bool:
        return not option.interruptible

    def order(self, applicable: Iterator[int], world: WorldState, tick: Tick) -> Iterable[int]:
        pool = list(applicable)
        weights = {i: self.options[i].weight for i in pool}
        drawn: list[int] = []
        positive = [i for i in pool if weights[i] > 0]
        while len(positive) > 1:
            total = sum(weights[i] for i in positive)
            u = self.rng.random() * total
            acc = 0.0
            pick = positive[-1]  # rounding: u at the very top lands on the last
            for i in positive:
                acc += weights[i]
                if u < acc:
                    pick = i
                    break
            drawn.append(pick)
            positive.remove(pick)
        drawn += positive
        drawn += [i for i in pool if weights[i] <= 0]
        for i in pool:
            tick.notes[i] = f"weight {weights[i]:g}"
        return drawn

    def kept_reason(self, i: int, cur: int) -> str:
        return f"{self.options[cur].behaviour.name} is in control and committed (no draw)"

    def choice_reason(self, chosen: int, tick: Tick) -> str:
        return f"drawn ({tick.notes.get(chosen, 'weight ?')})"

    def unchosen_reason(self, i: int, chosen: int, tick: Tick) -> str:
        top = self.options[chosen].behaviour.name
        return f"not drawn ({tick.notes.get(i, 'weight ?')}; {top} was)"

    def parameters(self) -> dict[str, object]:
        return {"seed": self.seed, **super().parameters()}
