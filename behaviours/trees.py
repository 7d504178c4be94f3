"""Trees of one policy alone, and the parameters a tree takes from the robot it drives.

A run that plays one policy instead of a tree (``tribots run --policy catch``, the scenario
runner's comparisons) builds it here, so that the runtime controller and the offline runner
build the same thing. ``robot`` is anything with the preset's fields (``v_max``,
``max_time``, ``command_delay_cycles``, ``observation_delay_cycles``): a simulator preset or
what a robot side stated in its welcome.
"""

from pathlib import Path
from typing import Any

from behaviours.arbitrator import PriorityArbitrator
from behaviours.base import Behaviour
from behaviours.handcoded import CatchIntercept, Stop
from behaviours.learned import LearnedIntercept

__all__ = ["catch_alone", "learned_alone", "preset_defaults"]


def learned_alone(
    policy: str | Path,
    preset: Any | None = None,
    name: str = "learned alone",
    compensated: bool = False,
) -> Behaviour:
    """A tree that plays a learned policy wherever there is a ball (no working-area gate), as
    the batch scorer plays it on ``preset`` (its speed limit and delays, for a compensating
    policy)."""
    d = preset_defaults(preset, compensated) if preset is not None else {}
    d.pop("horizon", None)
    learned = LearnedIntercept("learned", policy=policy, gated=False, **d)
    return PriorityArbitrator(name, [learned, Stop()])


def catch_alone(preset: Any, name: str = "catch alone", compensated: bool = False) -> Behaviour:
    """A tree of ``catch`` for every ball, configured as the batch policy is for ``preset``."""
    d = preset_defaults(preset, compensated)
    return PriorityArbitrator(name, [CatchIntercept("catch", **d), Stop()])


def preset_defaults(preset: Any, compensated: bool = False) -> dict[str, object]:
    """Parameters a tree should take from the simulated robot and loop: its speed limit, the
    episode length as the planning horizon, and the preset's delays, which behaviours predict
    through themselves unless the world state is already ``compensated`` (the world model's
    estimate is predicted to the time the command takes effect)."""
    return {
        "v_max": preset.v_max,
        "horizon": preset.max_time,
        "command_delay_cycles": 0 if compensated else preset.command_delay_cycles,
        "observation_delay_cycles": 0 if compensated else preset.observation_delay_cycles,
    }
