"""What an intercept environment is: a preset (with its delays), sensor noise, the working
area, and the spaces; shared by the single and the vector environment."""

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sim.cases import DEFAULT_TEST_SEED, make_cases
from sim.presets import Preset, get_preset
from sim.sensors import NoiseModel
from tribots.core.constants import ACTION_CYCLES, PHYSICS_DT
from tribots.core.mdp import N_ACTIONS, STATE_DIM

MAX_DELAY_CYCLES = ACTION_CYCLES - 1
"""Longest delay the environments model (cycles): shorter than the 0.24 s hold, so that only
the previous action is still in flight when a new one is chosen (as in training)."""
STANDARD_CASES = 50_000
"""Size of the standard test set ``tribots eval`` scores on: ``case`` i names its i-th case."""


@dataclass(frozen=True)
class EnvConfig:
    """The task an environment poses (see :func:`env_config` for the keyword arguments)."""

    preset: Preset
    noisy: bool
    exits_fail: bool
    """Leaving the working area ends an episode as a failure (as in training)."""
    working_area: tuple[float, float, float]
    """(x_lo, x_hi, y_max) of the ball in the ball frame (training's)."""
    noise: NoiseModel = NoiseModel()

    @property
    def max_actions(self) -> int:
        """Steps of the longest episode (the last one may be cut short by the time limit)."""
        return math.ceil(self.preset.max_steps / (ACTION_CYCLES * 4))

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of what can be observed: the ball within ``r_max`` plus what robot and ball
        can cover in an episode, velocities within the speed limit, the ball speed within its
        largest (noise widens position and velocity by six standard deviations)."""
        p = self.preset
        reach = p.r_max + (p.v_max + p.vb_max) * p.max_time
        vel = p.v_max * 1.001
        if self.noisy:
            n = self.noise
            reach += 6.0 * math.hypot(n.ball_sigma + n.ball_sigma_per_m * reach, n.pose_sigma)
            vel += 6.0 * n.odometry_sigma
        lo = np.array([-reach, -reach, -vel, -vel, 0.0])
        hi = np.array([reach, reach, vel, vel, p.vb_max])
        return lo, hi


def env_config(
    preset: "str | Preset" = "lattice",
    noisy: bool = False,
    command_delay_cycles: int | None = None,
    observation_delay_cycles: int | None = None,
    exits_fail: bool = True,
) -> EnvConfig:
    """The task of ``preset`` (``grid``, ``lattice``, ``delay`` or a :class:`Preset`), its
    delays replaced where given (control cycles, 0..5), with or without sensor noise."""
    from tribots.learning.train import working_area

    p = get_preset(preset) if isinstance(preset, str) else preset
    if not isinstance(p, Preset):
        raise ValueError(f"preset must be a preset name or a Preset, got {preset!r}")
    changes = {}
    for name, value in (
        ("command_delay_cycles", command_delay_cycles),
        ("observation_delay_cycles", observation_delay_cycles),
    ):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        if not 0 <= value <= MAX_DELAY_CYCLES:
            raise ValueError(f"{name} must be in 0..{MAX_DELAY_CYCLES}, got {value}")
        changes[name] = int(value)
    for name in ("command_delay_cycles", "observation_delay_cycles"):
        v = changes.get(name, getattr(p, name))
        if v > MAX_DELAY_CYCLES:
            raise ValueError(f"preset {p.name}: {name} {v} is over {MAX_DELAY_CYCLES}")
    if changes:
        p = dataclasses.replace(p, **changes)
    return EnvConfig(p, bool(noisy), bool(exits_fail), working_area(p))


def action_error(action: object) -> str | None:
    """Why ``action`` is not one of the 8 actions, or None if it is."""
    if isinstance(action, bool | np.bool_):
        return f"action must be an integer in 0..{N_ACTIONS - 1}, got {action!r}"
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    if not isinstance(action, int | np.integer) or not 0 <= action < N_ACTIONS:
        return f"action must be an integer in 0..{N_ACTIONS - 1}, got {action!r}"
    return None


@lru_cache(maxsize=4)
def standard_cases(preset: Preset, n: int, seed: int) -> np.ndarray:
    """The test set ``tribots eval --cases n --seed seed`` scores on (read-only, cached)."""
    cases = make_cases(preset, n, seed)
    cases.flags.writeable = False
    return cases


def named_case(preset: Preset, options: dict) -> tuple[np.ndarray, int]:
    """The initial state ``reset(options={"case": i, "cases": n, "test_seed": s})`` names:
    case i of the test set of n cases (default 50,000) drawn with seed s (default 2006)."""
    unknown = set(options) - {"case", "cases", "test_seed"}
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; use case, cases, test_seed")
    i, n = options["case"], options.get("cases", STANDARD_CASES)
    seed = options.get("test_seed", DEFAULT_TEST_SEED)
    for name, v in (("case", i), ("cases", n), ("test_seed", seed)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise ValueError(f"reset option {name} must be an integer, got {v!r}")
    if not 0 <= i < n:
        raise ValueError(f"case must be in 0..{n - 1} (a test set of {n} cases), got {i}")
    return standard_cases(preset, int(n), int(seed))[int(i)], int(i)


def seconds(steps: int) -> float:
    """Time of ``steps`` physics steps (s)."""
    return steps * PHYSICS_DT


__all__ = ["EnvConfig", "STANDARD_CASES", "STATE_DIM", "action_error", "env_config"]
