"""Policies trained outside (Stable-Baselines3, a user's own code): a callable from the 5-D
observation of ``tribots/Intercept-v0`` (the MDP state) to an action index 0..7, named
``module:callable`` and imported by dotted path; and the check of what it returns. The batch
scorer (:mod:`tribots.learning.external`) and the ``external_intercept`` behaviour play it.

A callable with a true ``batch`` attribute is called with all observations of a decision at
once, an ``(n, 5)`` array, and returns ``n`` actions.
"""

import importlib
import os
import re
import sys
from collections.abc import Callable

import numpy as np

from tribots.core.mdp import N_ACTIONS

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
