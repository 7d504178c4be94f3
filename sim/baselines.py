"""The hand-coded baselines as batch policies: ``naive`` and ``catch``.

The control laws are the kernels of :mod:`tribots.core.steering`; this module adapts them to
the :class:`sim.policies.Policy` interface and registers them by name.
"""

import numpy as np

from sim.policies import register_policy
from sim.presets import Preset
from tribots.core.latency import CommandsInFlight
from tribots.core.steering import catch_directions, catch_planned, naive_kernel


class NaivePolicy:
    """The paper's reference strategy: full speed at the ball."""

    name = "naive"

    def __init__(self) -> None:
        self._v_max = 0.0
        self._out = np.zeros((0, 2))

    def reset(self, preset: Preset, n: int) -> None:
        self._v_max = preset.v_max
        self._out = np.zeros((n, 2))

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        naive_kernel(obs, active, self._v_max, self._out)
        return self._out


register_policy("naive", NaivePolicy)


class CatchPolicy:
    """Our interceptor: get onto the ball's path and match its velocity (see the notes above).

    Uses the observation rows, the preset's ``v_max``, episode length and delays, and (on presets
    with delays) the commands it has issued since ``reset``, through which it predicts the rows
    to the time its command takes effect (:class:`tribots.core.latency.CommandsInFlight`); so
    ``act`` must be called once per control cycle, in order.
    """

    name = "catch"

    def __init__(self) -> None:
        self._v_max = 0.0
        self._horizon = 0.0
        self._out = np.zeros((0, 2))
        self._rows = np.zeros((0, 0))
        self._predicted = np.zeros((0, 0))
        self._in_flight = CommandsInFlight(0, 0, 0)

    def reset(self, preset: Preset, n: int) -> None:
        self._v_max = preset.v_max
        self._horizon = preset.max_time
        self._out = np.zeros((n, 2))
        self._in_flight = CommandsInFlight(
            n, preset.command_delay_cycles, preset.observation_delay_cycles
        )

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        if self._rows.shape != obs.shape:
            self._rows = np.empty_like(obs)
            self._predicted = np.empty_like(obs)
        catch_directions(obs, active, self._rows)
        rows = self._rows
        if self._in_flight.depth:
            self._in_flight.predict(rows, active, self._v_max, self._predicted)
            rows = self._predicted
        catch_planned(rows, active, self._v_max, self._horizon, self._out)
        self._in_flight.issued(self._out)
        return self._out


register_policy("catch", CatchPolicy)
