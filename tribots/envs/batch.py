"""The arrays of n intercept environments and one action's step over them: what the single
environment (a batch of one) and the vector environment share."""

import numpy as np

from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import STATE_DIM
from tribots.core.state import STATE_SIZE
from tribots.envs.config import EnvConfig
from tribots.envs.kernel import step_intercepts
from tribots.envs.noise import add_noise


class EnvBatch:
    """The state rows, delay history, counters and outputs :func:`step_intercepts` works on
    for ``n`` environments of ``config``."""

    def __init__(self, config: EnvConfig, n: int) -> None:
        self.config = config
        p = config.preset
        self.states = np.zeros((n, STATE_SIZE))
        self.history = np.zeros((n, max(1, p.observation_delay_cycles), STATE_SIZE))
        self.steps = np.zeros(n, dtype=np.int64)
        self.prev = np.zeros((n, 2))
        self.actions = np.zeros(n, dtype=np.int64)
        self.resetting = np.zeros(n, dtype=np.bool_)
        self.obs = np.zeros((n, STATE_DIM))
        self.reward = np.zeros(n)
        self.outcome = np.zeros(n, dtype=np.int8)

    def step(self) -> None:
        """Each environment not ``resetting`` takes its ``actions[i]`` (held 0.24 s)."""
        c = self.config
        p = c.preset
        x_lo, x_hi, y_max = c.working_area
        step_intercepts(
            self.states,
            self.history,
            self.steps,
            self.prev,
            self.actions,
            self.resetting,
            p.v_max,
            ACTION_CYCLES,
            p.command_delay_cycles,
            p.observation_delay_cycles,
            p.max_steps,
            int(c.exits_fail),
            x_lo,
            x_hi,
            y_max,
            self.obs,
            self.reward,
            self.outcome,
        )

    def observation(self, rng: np.random.Generator) -> np.ndarray:
        """A copy of the observations, with sensor noise from ``rng`` if the task is noisy
        (kept inside the observation space)."""
        obs = self.obs.copy()
        if self.config.noisy:
            add_noise(obs, self.config.noise, rng)
            lo, hi = self.config.observation_bounds()
            np.clip(obs, lo, hi, out=obs)
        return obs


__all__ = ["EnvBatch"]
