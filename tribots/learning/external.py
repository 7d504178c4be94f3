"""Policies trained outside (Stable-Baselines3, a user's own code) as batch policies: a
callable from the 5-D observation of ``tribots/Intercept-v0`` to an action index 0..7, named
``module:callable`` and imported by dotted path.

The scorer shows it what the environment would: the MDP state of what the controller sees,
every 0.24 s, holding the action in between. A callable with a true ``batch`` attribute is
called once per decision with all observations, an ``(n, 5)`` array, and returns ``n``
actions (a network scores 50,000 cases in a few calls instead of 650,000).
"""

import importlib
import os
import re
import sys
from collections.abc import Callable

import numpy as np

from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import N_ACTIONS, STATE_DIM, action_acceleration, row_mdp_state
from tribots.core.state import BUX, BUY

CALLABLE_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
"""``package.module:name`` or ``package.module:object.attribute``."""


class ExternalPolicyError(ValueError):
    """A ``module:callable`` that cannot be imported, or that returned something not an action."""


def is_callable_spec(spec: str) -> bool:
    """Whether ``spec`` has the form ``module:callable``."""
    return bool(CALLABLE_SPEC.match(spec))


def load_callable(spec: str) -> Callable:
    """Import the callable ``module:callable`` names (the working directory is searched too,
    as ``python -m`` does)."""
    if not is_callable_spec(spec):
        raise ExternalPolicyError(f"{spec!r} is not of the form module:callable")
    module_name, attr = spec.split(":", 1)
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())
    try:
        obj = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        raise ExternalPolicyError(f"policy {spec}: no module named {e.name!r}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ExternalPolicyError(
                f"policy {spec}: {module_name} has no attribute {attr!r}"
            ) from None
    if not callable(obj):
        raise ExternalPolicyError(f"policy {spec}: {attr} is not callable")
    return obj


def check_actions(spec: str, result: object, n: int) -> np.ndarray:
    """``result`` as ``n`` action indices, or an error naming the first bad one."""
    a = np.asarray(result)
    if a.shape == () and n == 1:
        a = a.reshape(1)
    if a.shape != (n,):
        raise ExternalPolicyError(
            f"policy {spec} returned shape {a.shape} for {n} observations; "
            f"expected {n} action indices 0..{N_ACTIONS - 1}"
        )
    if a.dtype.kind == "b" or a.dtype.kind not in "iuf":
        raise ExternalPolicyError(
            f"policy {spec} returned {a.flat[0]!r}; an action is an index 0..{N_ACTIONS - 1}"
        )
    bad = (a < 0) | (a >= N_ACTIONS) | (a != np.floor(a))
    if bad.any():
        raise ExternalPolicyError(
            f"policy {spec} returned {a[bad][0].item()!r}; an action is an index 0..{N_ACTIONS - 1}"
        )
    return a.astype(np.int64)


class CallablePolicy:
    """A ``module:callable`` played by the batch scorer (module docstring)."""

    def __init__(self, fn: Callable, name: str) -> None:
        self.fn = fn
        self.name = name
        self.batch = bool(getattr(fn, "batch", False))
        self._out = np.zeros((0, 2))
        self._x = np.zeros(STATE_DIM)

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
        x = np.empty((rows.size, STATE_DIM))
        for j, i in enumerate(rows):
            row_mdp_state(obs[i], self._x)
            x[j] = self._x
        acts = self.actions(x)
        self._out[:] = 0.0
        for j, i in enumerate(rows):
            self._out[i] = action_acceleration(int(acts[j]), obs[i, BUX], obs[i, BUY])
        return self._out
