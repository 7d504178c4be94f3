"""``InterceptEnv``: the intercept task as a Gymnasium environment, the MDP training uses.

* observation: the 5-D MDP state in the ball frame (ball x, y relative to the robot, robot
  vx, vy, ball speed), float64, as :func:`tribots.core.mdp.row_mdp_state` gives it (delayed
  on presets with an observation delay; with ``noisy`` plus sensor noise);
* action: ``Discrete(8)``, an acceleration of 4 m/s^2 in direction k * 45 degrees of the ball
  frame, held 0.24 s (6 control cycles, 24 physics steps);
* reward: -0.2 per step, -0.2 + 500 on the step that intercepts, -2.5 (the value of endless
  punishment, training's target) on a failing end: a touch that is not an intercept, or with
  ``exits_fail`` the ball leaving training's working area;
* terminated on an intercept or a failing end; truncated at the preset's time limit (3.0 s:
  the 13th step is cut to 0.12 s), a touch on the last physics step winning.

``reset(seed=...)`` draws the initial state from the test-case distribution (``make_cases``'s);
``reset(options={"case": i})`` plays case i of the standard test set ``tribots eval`` scores
(50,000 cases, seed 2006; ``cases`` and ``test_seed`` name another), so an episode here can
be compared with the scorer's.
"""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sim.cases import draw_cases
from sim.presets import Preset
from tribots.core.constants import ACTION_CYCLES
from tribots.core.mdp import N_ACTIONS, STATE_DIM, row_mdp_state
from tribots.core.state import BX, BY, OUTCOME_NAMES, RUNNING, RX, RY, TIMEOUT
from tribots.envs.batch import EnvBatch
from tribots.envs.config import action_error, env_config, named_case, seconds
from tribots.envs.kernel import EXIT

OUTCOMES = (*OUTCOME_NAMES, "exit")
"""Names of the outcome codes: the simulator's, and ``exit`` (the ball left the area)."""


class InterceptEnv(gym.Env):
    """One intercept episode at a time (module docstring); ``info`` has ``outcome``
    (``running``, ``intercept``, ``contact``, ``timeout``, ``exit``), ``time`` (s) and
    ``case`` (the test case's index, or None for a drawn one)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1.0 / (ACTION_CYCLES * 0.04)}

    def __init__(
        self,
        preset: "str | Preset" = "lattice",
        noisy: bool = False,
        command_delay_cycles: int | None = None,
        observation_delay_cycles: int | None = None,
        exits_fail: bool = True,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = env_config(
            preset, noisy, command_delay_cycles, observation_delay_cycles, exits_fail
        )
        self.render_mode = render_mode
        lo, hi = self.config.observation_bounds()
        self.observation_space = spaces.Box(lo, hi, (STATE_DIM,), np.float64)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self._batch = EnvBatch(self.config, 1)
        self._case: int | None = None
        self._started = False
        self._track: list[tuple[float, float, float, float]] = []

    @property
    def preset(self) -> Preset:
        return self.config.preset

    @property
    def state(self) -> np.ndarray:
        """The true simulator state row now (a copy)."""
        return self._batch.states[0].copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if options and "case" in options:
            row, self._case = named_case(self.preset, options)
        elif options:
            raise ValueError(f"unknown reset options {sorted(options)}; use case, cases, test_seed")
        else:
            row, self._case = draw_cases(self.preset, 1, self.np_random)[0], None
        self._batch.states[0] = row
        self._batch.steps[0] = 0
        self._batch.prev[:] = 0.0
        self._batch.outcome[0] = RUNNING
        self._started = True
        x = np.empty(STATE_DIM)
        row_mdp_state(self._batch.states[0], x)
        self._batch.obs[0] = x
        self._track = [self._position()]
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._batch.outcome[0] != RUNNING:
            raise RuntimeError(f"the episode has ended ({self.outcome}); call reset()")
        why = action_error(action)
        if why is not None:
            raise ValueError(why)
        self._batch.actions[0] = int(action)
        self._batch.step()
        if self.render_mode is not None:
            self._track.append(self._position())
        o = int(self._batch.outcome[0])
        terminated = o not in (RUNNING, TIMEOUT)
        truncated = o == TIMEOUT
        reward = float(self._batch.reward[0])
        return self._observation(), reward, terminated, truncated, self._info()

    @property
    def outcome(self) -> str:
        """``running``, ``intercept``, ``contact``, ``timeout`` or ``exit``."""
        return OUTCOMES[int(self._batch.outcome[0])]

    @property
    def time(self) -> float:
        """Simulated time since the reset (s); at the end, the time of the outcome."""
        return seconds(int(self._batch.steps[0]))

    def _observation(self) -> np.ndarray:
        return self._batch.observation(self.np_random)[0]

    def _info(self) -> dict:
        return {"outcome": self.outcome, "time": self.time, "case": self._case}

    def _position(self) -> tuple[float, float, float, float]:
        s = self._batch.states[0]
        return (float(s[RX]), float(s[RY]), float(s[BX]), float(s[BY]))

    def render(self) -> np.ndarray | None:
        """The field as an RGB array (``render_mode="rgb_array"``): the ball's path, the
        robot's, the start and, once ended, the outcome (as ``trajectories.png`` draws them)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        from tribots.envs.render import draw_episode

        title = f"{self.preset.name}" + ("" if self._case is None else f" case {self._case}")
        return draw_episode(np.asarray(self._track), self.outcome, self.time, title)


__all__ = ["EXIT", "OUTCOMES", "InterceptEnv"]
