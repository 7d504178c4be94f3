"""Benchmark of the Gymnasium environments: env steps per second of the vector environment
(4,096 sub-environments, one numba call per 0.24 s step) and of the single one, on one core,
beside the numba floor measured in the same run.

A step is 24 physics steps, so the floor in env steps is the bare physics floor over 24; the
ratio says how close the environments run to the model's bare cost on this machine at this
hour (their speed varies up to fourfold). Actions are uniform random, drawn beforehand.

That floor steps a robot driving away from a ball that has stopped straight ahead, whose
bearing's arctangent (``atan2(0, x < 0)``) libm answers on a fast path three times quicker
than for the bearings of real episodes, and the arctangent is most of a physics step; so the
environments cannot reach it. Beside it, ``cases_floor``: the same physics (motion,
orientation controller, touch test: nothing of the environment) on the test-case distribution
and the same random actions, 24 steps per row or until a touch, in physics steps per second;
``vector_to_cases_floor`` is how close the vector environment runs to that.
"""

import time

import numpy as np
from numba import njit

from sim.cases import draw_cases
from sim.presets import get_preset
from tribots.benchmarks.floor import physics_floor
from tribots.core.constants import ACTION_CYCLES, CYCLE_STEPS
from tribots.core.contact import touch_outcome
from tribots.core.mdp import action_accelerations
from tribots.core.model import clip_acceleration, motion
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, OMEGA, RVX, RVY, RX, RY

TARGET_STEPS_PER_S = 500_000
"""The vector environment's target with 4,096 environments on one core."""


def _vector_runner(num_envs: int, steps: int, seed: int):
    from tribots.envs.vector import InterceptVectorEnv

    env = InterceptVectorEnv(num_envs, "lattice")
    actions = np.random.default_rng(seed).integers(0, 8, (steps, num_envs))
    env.reset(seed=seed)
    env.step(actions[0])  # compile (or load the cache) outside the timing

    def run() -> float:
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for k in range(steps):
            env.step(actions[k])
        return steps * num_envs / (time.perf_counter() - t0)

    return run


@njit(cache=True)
def _roll_cases(rows: np.ndarray, acc: np.ndarray, v_max: float, hold: int) -> int:
    """Each row rolled out under its acceleration for ``hold`` physics steps or until a touch;
    the number of steps taken."""
    done = 0
    for i in range(rows.shape[0]):
        s = rows[i]
        ux, uy = s[BUX], s[BUY]
        ax, ay = clip_acceleration(acc[i, 0], acc[i, 1])
        rx, ry, vx, vy, h, w, bx, by, sp = (
            s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED]
        )  # fmt: skip
        for _ in range(hold):
            rx, ry, vx, vy, h, w, bx, by, sp = motion(
                rx, ry, vx, vy, h, w, bx, by, ux, uy, sp, ax, ay, v_max
            )
            done += 1
            if touch_outcome(rx, ry, h, vx, vy, bx, by, ux, uy, sp) != 0:
                break
        s[RX], s[RY], s[RVX], s[RVY], s[HEADING], s[OMEGA], s[BX], s[BY], s[BSPEED] = (
            rx, ry, vx, vy, h, w, bx, by, sp
        )  # fmt: skip
    return done


def _cases_floor_runner(num_envs: int, steps: int, seed: int):
    """Bare physics steps per second on rows of the test-case distribution under the
    benchmark's random actions (module docstring)."""
    preset = get_preset("lattice")
    rng = np.random.default_rng(seed)
    start = draw_cases(preset, num_envs, rng)
    actions = rng.integers(0, 8, (steps, num_envs))
    acc = [action_accelerations(a, start[:, BUX], start[:, BUY]) for a in actions]
    hold = ACTION_CYCLES * CYCLE_STEPS
    _roll_cases(start.copy(), acc[0], preset.v_max, hold)  # compile outside the timing

    def run() -> float:
        rows = start.copy()
        t0 = time.perf_counter()
        n = sum(_roll_cases(rows, a, preset.v_max, hold) for a in acc)
        return n / (time.perf_counter() - t0)

    return run


def _single_runner(steps: int, seed: int):
    from tribots.envs.intercept import InterceptEnv

    env = InterceptEnv("lattice")
    actions = np.random.default_rng(seed).integers(0, 8, steps)
    env.reset(seed=seed)
    env.step(0)

    def run() -> float:
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for k in range(steps):
            _, _, te, tr, _ = env.step(actions[k])
            if te or tr:
                env.reset()
        return steps / (time.perf_counter() - t0)

    return run


def bench_gym(
    num_envs: int = 4096, steps: int = 100, single_steps: int = 20_000, repeats: int = 3,
    seed: int = 1,
) -> dict:  # fmt: skip
    """Env steps per second of the vector and the single environment and the physics floor,
    each the best of ``repeats`` runs, the three interleaved so that each repeat sees the
    machine at one moment; ``vector_to_floor`` is the ratio of the bests."""
    vector, single = _vector_runner(num_envs, steps, seed), _single_runner(single_steps, seed)
    cases = _cases_floor_runner(num_envs, steps, seed)
    v, s, f, c = [], [], [], []
    for _ in range(repeats):
        v.append(vector())
        f.append(physics_floor(repeats=1))
        c.append(cases())
        s.append(single())
    per_env_step = ACTION_CYCLES * CYCLE_STEPS
    floor_env = max(f) / per_env_step
    return {
        "vector_steps_per_s": max(v),
        "num_envs": num_envs,
        "single_steps_per_s": max(s),
        "floor_physics_steps_per_s": max(f),
        "floor_env_steps_per_s": floor_env,
        "vector_to_floor": max(v) / floor_env,
        "single_to_floor": max(s) / floor_env,
        "vector_to_floor_each": [x / (y / per_env_step) for x, y in zip(v, f, strict=True)],
        "cases_floor_physics_steps_per_s": max(c),
        "vector_to_cases_floor": max(v) / (max(c) / per_env_step),
        "target_steps_per_s": TARGET_STEPS_PER_S,
        "target_met": max(v) >= TARGET_STEPS_PER_S,
        "preset": "lattice",
        "cores": 1,
    }
