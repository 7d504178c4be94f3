"""Policies from the 5-D observation of ``tribots/Intercept-v0`` to an action, for the tests
of the environments and of ``--policy module:callable`` (``gym_support:NAME``)."""

from functools import lru_cache

import numpy as np

from behaviours.base import package_data
from tribots.core.approx import features, q_values
from tribots.core.mdp import STATE_DIM, canonical_state, greedy_action, mirror_action
from tribots.core.policyfile import PolicyFile, load_policy_file


@lru_cache(maxsize=4)
def shipped(preset: str = "lattice") -> PolicyFile:
    return load_policy_file(package_data() / f"intercept-{preset}.policy")


def greedy(obs: np.ndarray, preset: str = "lattice") -> int:
    """The shipped policy's greedy action in observation ``obs``, as training chooses it."""
    pf = shipped(preset)
    m = pf.qmap
    x = np.array(obs, dtype=np.float64)
    mirrored = bool(canonical_state(x)) if pf.mirror else False
    idx = np.empty(STATE_DIM + 1, dtype=np.int64)
    w = np.empty(STATE_DIM + 1)
    q = np.empty(8)
    k = features(m.kind, x, m.knots, m.counts, m.strides, idx, w)
    q_values(m.W, idx, w, k, q)
    a = int(greedy_action(q))
    return mirror_action(a) if mirrored else a


def learned(obs: np.ndarray) -> int:
    """``gym_support:learned``: the shipped lattice policy, one observation at a time."""
    return greedy(obs)


def learned_batch(obs: np.ndarray) -> np.ndarray:
    """``gym_support:learned_batch``: the same, all observations of a decision at once."""
    return np.array([greedy(o) for o in obs])


learned_batch.batch = True


def always_zero(obs: np.ndarray) -> int:
    """Full acceleration along the ball's direction of motion, whatever happens."""
    return 0


def out_of_range(obs: np.ndarray) -> int:
    return 8


def not_an_index(obs: np.ndarray) -> float:
    return 1.5


NOT_CALLABLE = 3
