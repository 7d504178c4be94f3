"""``InterceptVectorEnv``: N intercept environments stepped together in one numba call per
0.24 s step (the kernel the single environment runs, :mod:`tribots.envs.kernel`).

Each sub-environment is :class:`tribots.envs.intercept.InterceptEnv` (same observation,
actions, rewards, ends). Autoreset is Gymnasium 1.x's default, ``NEXT_STEP``: the step after a
sub-environment's episode ends ignores its action and returns the first observation of a new
episode, drawn from the test-case distribution, with reward 0 and neither terminated nor
truncated. With ``autoreset_mode=AutoresetMode.SAME_STEP`` (what Stable-Baselines3 expects)
the step that ends an episode returns the new episode's first observation, the last one in
``info["final_obs"]`` (rows where ``info["_final_obs"]``). ``info`` holds ``outcome``
(codes: 0 running, 1 intercept, 2 contact, 3 timeout, 4 exit; names in ``InterceptEnv``'s
``OUTCOMES``) and ``time`` (s) per sub-environment, of the episode the step played.
"""

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils.seeding import np_random
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sim.cases import draw_cases
from sim.presets import Preset
from tribots.core.constants import PHYSICS_DT
from tribots.core.mdp import N_ACTIONS, STATE_DIM, mdp_states
from tribots.core.state import RUNNING, TIMEOUT
from tribots.envs.batch import EnvBatch
from tribots.envs.config import env_config, named_case


class InterceptVectorEnv(VectorEnv):
    """``num_envs`` intercept environments on the batch kernel (module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        preset: "str | Preset" = "lattice",
        noisy: bool = False,
        command_delay_cycles: int | None = None,
        observation_delay_cycles: int | None = None,
        exits_fail: bool = True,
        render_mode: str | None = None,
        autoreset_mode: "AutoresetMode | str" = AutoresetMode.NEXT_STEP,
    ) -> None:
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}"
            ) from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use InterceptEnv")
        self.config = env_config(
            preset, noisy, command_delay_cycles, observation_delay_cycles, exits_fail
        )
        n = self.num_envs = int(num_envs)
        self.render_mode = None
        lo, hi = self.config.observation_bounds()
        self.single_observation_space = spaces.Box(lo, hi, (STATE_DIM,), np.float64)
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._batch = EnvBatch(self.config, n)
        self._done = np.zeros(n, dtype=np.bool_)
        self._started = False

    @property
    def preset(self) -> Preset:
        return self.config.preset

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """Start every sub-environment: cases drawn from the distribution (``seed`` seeds
        the generator every later draw comes from), or ``options={"case": [i0, ...]}``, one
        standard test case per sub-environment (``cases``, ``test_seed`` as for the single
        environment)."""
        if isinstance(seed, list | tuple):
            raise ValueError("seed must be an integer or None (one generator draws for all)")
        if seed is not None:
            self._np_random, self._np_random_seed = np_random(seed)
        if options and "case" in options:
            cases = np.asarray(options["case"])
            if cases.shape != (self.num_envs,):
                raise ValueError(
                    f"options['case'] must give one case per sub-environment "
                    f"({self.num_envs}), got shape {cases.shape}"
                )
            rest = {k: v for k, v in options.items() if k != "case"}
            for j, i in enumerate(cases):
                self._batch.states[j] = named_case(self.preset, {"case": int(i), **rest})[0]
        elif options:
            raise ValueError(f"unknown reset options {sorted(options)}; use case, cases, test_seed")
        else:
            self._batch.states[:] = draw_cases(self.preset, self.num_envs, self.np_random)
        self._batch.resetting[:] = True
        self._batch.step()
        self._batch.resetting[:] = False
        self._done[:] = False
        self._started = True
        return self._observation(), self._info()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions)
        if a.shape != (self.num_envs,) or a.dtype.kind not in "iu":
            raise ValueError(
                f"actions must be {self.num_envs} integers in 0..{N_ACTIONS - 1}, "
                f"got {a.dtype} of shape {a.shape}"
            )
        if a.size and (a.min() < 0 or a.max() >= N_ACTIONS):
            bad = a[(a < 0) | (a >= N_ACTIONS)][0]
            raise ValueError(f"actions must be integers in 0..{N_ACTIONS - 1}, got {bad}")
        self._batch.actions[:] = a
        done = self._done
        k = int(np.count_nonzero(done))
        if k:
            self._batch.states[done] = draw_cases(self.preset, k, self.np_random)
        np.copyto(self._batch.resetting, done)
        self._batch.step()
        o = self._batch.outcome
        terminated = (o != RUNNING) & (o != TIMEOUT)
        truncated = o == TIMEOUT
        np.logical_or(terminated, truncated, out=self._done)
        info = self._info()
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            return self._same_step(terminated, truncated, info)
        return self._observation(), self._batch.reward.copy(), terminated, truncated, info

    def _same_step(
        self, terminated: np.ndarray, truncated: np.ndarray, info: dict
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """SAME_STEP: the ended sub-environments start anew now (their counters cleared, the
        first observation the MDP state of the new case, as the kernel's reset gives it)."""
        done = self._done.copy()
        final = self._observation()
        k = int(np.count_nonzero(done))
        if k:
            new = draw_cases(self.preset, k, self.np_random)
            self._batch.states[done] = new
            self._batch.steps[done] = 0
            self._batch.prev[done] = 0.0
            self._batch.obs[done] = mdp_states(new)
        self._done[:] = False
        info["final_obs"] = final
        info["_final_obs"] = done
        obs = self._observation() if k else final
        return obs, self._batch.reward.copy(), terminated, truncated, info

    def _observation(self) -> np.ndarray:
        return self._batch.observation(self.np_random)

    def _info(self) -> dict:
        return {"outcome": self._batch.outcome.copy(), "time": self._batch.steps * PHYSICS_DT}


__all__ = ["InterceptVectorEnv"]
