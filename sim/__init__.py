"""The simulator of the reference model (``SPEC-intercept.md``): physics, presets, test cases,
batch and single-episode runners, baselines and scoring."""

from sim import baselines as _baselines  # noqa: F401  (registers the baseline policies)
from sim.batch import BatchSim, Episode
from sim.cases import DEFAULT_TEST_SEED, make_cases
from sim.policies import Policy, make_policy, policy_names, register_policy
from sim.presets import PRESETS, Preset, get_preset
from sim.scoring import Score, score_policy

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
