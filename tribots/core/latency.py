"""Prediction through the commands in flight: one implementation for everyone who needs it.

A controller decides on a state that is ``observation_delay_cycles`` old, and its command
acts ``command_delay_cycles`` after it is issued. Everything in between is already decided:
the commands issued before. :class:`CommandsInFlight` keeps those (one acceleration per
control cycle and row) and knows which of them act between the observed state and the moment
the command decided now takes effect; :func:`predict_rows` runs the reference model through
them. The batch policies (``sim.baselines``, ``tribots.learning.batch_policy``) and the
offline runner's view of the true state (``tribots.evaluation.scenario``) predict with it;
the world model (``worldmodel``) does the same for the estimate, from its own command log.
"""

import numpy as np
from numba import njit

from tribots.core.constants import CYCLE_STEPS
from tribots.core.model import motion_step

__all__ = ["CommandsInFlight", "predict_rows"]


@njit(cache=True)
def predict_rows(
    obs: np.ndarray,
    active: np.ndarray,
    issued: np.ndarray,
    first: int,
    v_max: float,
    out: np.ndarray,
) -> None:
    """Predict each active row of ``obs`` through the commands ``issued[i, first:]``.

    Each command acts for one control cycle, oldest first; rows of ended episodes are copied.
    This is the latency compensation of a controller that knows its own recent commands.
    """
    # element copies: a slice copy compiles numba's shape error message (~4 s, a fresh cache);
    # the check is the one the slice copy made
    m = obs.shape[1]
    if out.shape[1] != m:
        raise ValueError("predict_rows: out's rows are not obs's")
    for i in range(obs.shape[0]):
        for k in range(m):
            out[i, k] = obs[i, k]
        if not active[i]:
            continue
        for j in range(first, issued.shape[1]):
            for _ in range(CYCLE_STEPS):
                motion_step(out[i], issued[i, j, 0], issued[i, j, 1], v_max)


class CommandsInFlight:
    """The accelerations issued for ``rows`` rows, newest last, over the last
    ``command_delay_cycles + observation_delay_cycles`` control cycles (zero before the first:
    nothing acts before a command does).

    ``predict`` runs observed rows to the moment the command decided now takes effect;
    ``issued`` records the command of this cycle. Call them in that order, once per cycle.
    """

    def __init__(self, rows: int, command_delay_cycles: int, observation_delay_cycles: int) -> None:
        self.command_delay_cycles = int(command_delay_cycles)
        self.observation_delay_cycles = int(observation_delay_cycles)
        self.accelerations = np.zeros(
            (rows, self.command_delay_cycles + self.observation_delay_cycles, 2)
        )
        """Per row, the accelerations issued, oldest first."""
        self.count = 0
        """Commands issued so far (the observed state is never older than the first)."""

    @property
    def depth(self) -> int:
        """How many cycles of commands are kept (0: no delays, nothing to predict)."""
        return self.accelerations.shape[1]

    def first(self) -> int:
        """Index of the oldest command that acts after the observed state: the observed state
        is ``min(count, observation delay)`` cycles old and the command decided now waits
        behind ``command delay`` newer ones."""
        return (
            self.depth - self.command_delay_cycles - min(self.count, self.observation_delay_cycles)
        )

    def predict(self, obs: np.ndarray, active: np.ndarray, v_max: float, out: np.ndarray) -> None:
        """``out`` = the active rows of ``obs`` predicted through the commands in flight."""
        predict_rows(obs, active, self.accelerations, self.first(), v_max, out)

    def issued(self, acceleration: np.ndarray) -> None:
        """This cycle's accelerations (one row each, or one pair for a single row)."""
        if self.depth:
            a = self.accelerations
            a[:, :-1] = a[:, 1:]
            a[:, -1] = acceleration
        self.count += 1
