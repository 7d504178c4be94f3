"""Trees of one policy alone, and the parameters a tree takes from the robot it drives.

A run that plays one policy instead of a tree (``tribots run --policy catch``, the scenario
runner's comparisons) builds it here, so that the runtime controller and the offline runner
build the same thing. ``robot`` is anything with the preset's fields (``v_max``,
``max_time``): a simulator preset or what a robot side stated in its welcome. The delays are
not the tree's business: the world it is given is already predicted to command time.
"""

from pathlib import Path
from typing import Any

from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import Behaviour
from behaviours.catch import CatchIntercept
from behaviours.handcoded import DEFAULT_V_MAX, Stop
from behaviours.learned import LearnedIntercept

__all__ = ["catch_alone", "learned_alone", "preset_defaults"]


def learned_alone(
    policy: str | Path,
    name: str = "learned alone",
    lookahead: int = 0,
    v_max: float = DEFAULT_V_MAX,
) -> Behaviour:
    """A tree that plays a learned policy wherever there is a ball (no working-area gate), as
    the batch scorer plays it; planning ``lookahead`` actions ahead for a robot of ``v_max``."""
    learned = LearnedIntercept(
        "learned", policy=policy, gated=False, lookahead=lookahead, v_max=v_max
    )
    return PriorityArbitrator(name, [learned, Stop()])


def catch_alone(preset: Any, name: str = "catch alone") -> Behaviour:
    """A tree of ``catch`` for every ball, configured as the batch policy is for ``preset``."""
    catch = CatchIntercept("catch", v_max=preset.v_max, horizon=preset.max_time)
    return PriorityArbitrator(name, [catch, Stop()])


def preset_defaults(preset: Any) -> dict[str, object]:
    """Parameters a tree should take from the simulated robot: its speed limit, the episode
    length as the planning horizon, and its preset's name (which names the shipped policy)."""
    return {"v_max": preset.v_max, "horizon": preset.max_time, "preset": preset.name}
