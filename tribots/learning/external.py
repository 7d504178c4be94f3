"""Policies trained outside as batch policies: a ``module:callable`` from the observation of
``tribots/Intercept-v0`` to an action (:mod:`tribots.core.callables`), played by the batch
scorer as the environment would play it: the MDP state of what the controller sees, every
0.24 s, the action held in between. A ``batch`` callable gets all observations of a decision
at once (a network scores 50,000 cases in 13 calls instead of 650,000).
"""

from collections.abc import Callable

import numpy as np

from tribots.core.callables import (
    ExternalPolicyError,
    check_actions,
    is_callable_spec,
    load_callable,
)
from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import action_accelerations, mdp_states
from tribots.core.state import BUX, BUY

__all__ = [
    "CallablePolicy",
    "ExternalPolicyError",
    "check_actions",
    "is_callable_spec",
    "load_callable",
]


class CallablePolicy:
    """A ``module:callable`` played by the batch scorer (module docstring)."""

    def __init__(self, fn: Callable, name: str) -> None:
        self.fn = fn
        self.name = name
        self.batch = bool(getattr(fn, "batch", False))
        self._out = np.zeros((0, 2))

    @classmethod
    def load(cls, spec: str) -> "CallablePolicy":
        return cls(load_callable(spec), spec)

    def reset(self, preset: object, n: int) -> None:
        self._out = np.zeros((n, 2))

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """The callable's actions for observation rows ``obs`` (n, 5), checked."""
        if self.batch:
            return check_actions(self.name, self.fn(obs), obs.shape[0])
        return np.array(
            [check_actions(self.name, self.fn(obs[i].copy()), 1)[0] for i in range(len(obs))],
            dtype=np.int64,
        )

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        if cycle % ACTION_CYCLES:
            return self._out
        rows = np.flatnonzero(active)
        if rows.size == 0:
            return self._out
        seen = obs[rows]
        acts = self.actions(mdp_states(seen))
        self._out[:] = 0.0
        self._out[rows] = action_accelerations(acts, seen[:, BUX], seen[:, BUY])
        return self._out
