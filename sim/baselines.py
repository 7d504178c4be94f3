"""The hand-coded baselines as batch policies: ``naive`` and ``catch``.

The control laws are the kernels of :mod:`tribots.core.steering`; this module adapts them to
the :class:`sim.policies.Policy` interface and registers them by name.
"""

import numpy as np

from sim.policies import register_policy
from sim.presets import Preset
from tribots.core.steering import catch_kernel, naive_kernel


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
    with delays) the commands it has issued since ``reset``; so ``act`` must be called once per
    control cycle, in order.
    """

    name = "catch"

    def __init__(self) -> None:
        self._v_max = 0.0
        self._horizon = 0.0
        self._command_delay = 0
        self._observation_delay = 0
        self._out = np.zeros((0, 2))
        self._issued = np.zeros((0, 0, 2))

    def reset(self, preset: Preset, n: int) -> None:
        self._v_max = preset.v_max
        self._horizon = preset.max_time
        self._command_delay = preset.command_delay_cycles
        self._observation_delay = preset.observation_delay_cycles
        self._out = np.zeros((n, 2))
        # the last commands issued, oldest first (zero: nothing acts before the first one)
        self._issued = np.zeros((n, self._command_delay + self._observation_delay, 2))

    def act(self, obs: np.ndarray, active: np.ndarray, cycle: int) -> np.ndarray:
        h = self._issued.shape[1]
        # the commands that act from the observed state (min(cycle, observation delay) cycles
        # old) until this one does (command delay cycles from now): the newest ones issued
        first = h - self._command_delay - max(0, min(cycle, self._observation_delay))
        catch_kernel(obs, active, self._issued, first, self._v_max, self._horizon, self._out)
        if h:
            self._issued[:, :-1] = self._issued[:, 1:]
            self._issued[:, -1] = self._out
        return self._out


register_policy("catch", CatchPolicy)
