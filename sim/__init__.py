"""The simulator of the reference model (``SPEC-intercept.md``): physics, presets, test cases,
batch and single-episode runners, baselines and scoring.

The names below are loaded on first use (PEP 562), so that what needs only a preset's numbers
(``tribots --help`` lists them) does not load numba and numpy with the runners.
"""

import importlib

_WHERE = {
    "BatchSim": "sim.batch",
    "Episode": "sim.batch",
    "DEFAULT_TEST_SEED": "sim.presets",
    "make_cases": "sim.cases",
    "Policy": "sim.policies",
    "make_policy": "sim.policies",
    "policy_names": "sim.policies",
    "register_policy": "sim.policies",
    "PRESETS": "sim.presets",
    "Preset": "sim.presets",
    "get_preset": "sim.presets",
    "Score": "sim.scoring",
    "score_policy": "sim.scoring",
}

__all__ = [
    "BatchSim",
    "DEFAULT_TEST_SEED",
    "Episode",
    "PRESETS",
    "Policy",
    "Preset",
    "Score",
    "get_preset",
    "make_cases",
    "make_policy",
    "policy_names",
    "register_policy",
    "score_policy",
]


def __getattr__(name: str) -> object:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
