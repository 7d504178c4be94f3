"""The policy interface of the batch simulator, and the registry of named policies.

A policy maps what the controller sees (state rows, see ``tribots.core.state``) to world-frame
accelerations, for all episodes of a batch at once. It is told the control cycle so that a
policy which holds its action (the learned one holds each for 0.24 s) can keep count.
"""

from collections.abc import Callable
from typing import Protocol

import numpy as np

from sim.presets import Preset


class Policy(Protocol):
    """A controller that can be scored on a batch of episodes."""

    name: str

    def reset(self, preset: Preset, n: int) -> None:
        """Start ``n`` new episodes of ``preset``."""

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        """Return an ``(n, 2)`` array of world-frame accelerations for the ``n`` episodes.

        ``obs`` is ``(n, STATE_SIZE)``; rows where ``active`` is False have ended and their
        commands are ignored.
        """


_REGISTRY: dict[str, Callable[[], Policy]] = {}


def register_policy(name: str, factory: Callable[[], Policy]) -> None:
    """Make a policy available under ``name`` to ``tribots eval`` and ``tribots run``."""
    _REGISTRY[name] = factory


def _with_baselines() -> dict[str, Callable[[], Policy]]:
    """The registry, with the baseline policies in it (their module registers them)."""
    import sim.baselines  # noqa: F401

    return _REGISTRY


def policy_names() -> list[str]:
    return sorted(_with_baselines())


def make_policy(name: str) -> Policy:
    """Build the policy called ``name``, with an error that lists the known names."""
    try:
        factory = _with_baselines()[name]
    except KeyError:
        raise ValueError(
            f"unknown policy {name!r}; known policies: {', '.join(policy_names())}"
        ) from None
    return factory()
