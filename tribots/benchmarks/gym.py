"""Benchmark of the Gymnasium environments: env steps per second of the vector environment
(4,096 sub-environments, one numba call per 0.24 s step) and of the single one, on one core,
beside the numba floor measured in the same run.

A step is 24 physics steps, so the floor in env steps is the bare physics floor over 24; the
ratio says how close the environments run to the model's bare cost on this machine at this
hour (their speed varies up to fourfold). Actions are uniform random, drawn beforehand.
"""

import time

import numpy as np

from tribots.benchmarks.floor import physics_floor
from tribots.core.constants import ACTION_CYCLES, CYCLE_STEPS

TARGET_STEPS_PER_S = 500_000
"""The vector environment's target with 4,096 environments on one core."""


def _vector_rate(num_envs: int, steps: int, repeats: int, seed: int) -> float:
    from tribots.envs.vector import InterceptVectorEnv

    env = InterceptVectorEnv(num_envs, "lattice")
    actions = np.random.default_rng(seed).integers(0, 8, (steps, num_envs))
    env.reset(seed=seed)
    env.step(actions[0])  # compile (or load the cache) outside the timing
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for k in range(steps):
            env.step(actions[k])
        best = max(best, steps * num_envs / (time.perf_counter() - t0))
    return best


def _single_rate(steps: int, repeats: int, seed: int) -> float:
    from tribots.envs.intercept import InterceptEnv

    env = InterceptEnv("lattice")
    actions = np.random.default_rng(seed).integers(0, 8, steps)
    env.reset(seed=seed)
    env.step(0)
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for k in range(steps):
            _, _, te, tr, _ = env.step(actions[k])
            if te or tr:
                env.reset()
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def bench_gym(
    num_envs: int = 4096, steps: int = 100, single_steps: int = 20_000, repeats: int = 3,
    seed: int = 1,
) -> dict:  # fmt: skip
    """Env steps per second of the vector and the single environment (best of ``repeats``),
    and the physics floor of the same run."""
    vector = _vector_rate(num_envs, steps, repeats, seed)
    single = _single_rate(single_steps, repeats, seed)
    floor = physics_floor()
    floor_env = floor / (ACTION_CYCLES * CYCLE_STEPS)
    return {
        "vector_steps_per_s": vector,
        "num_envs": num_envs,
        "single_steps_per_s": single,
        "floor_physics_steps_per_s": floor,
        "floor_env_steps_per_s": floor_env,
        "vector_to_floor": vector / floor_env,
        "single_to_floor": single / floor_env,
        "target_steps_per_s": TARGET_STEPS_PER_S,
        "target_met": vector >= TARGET_STEPS_PER_S,
        "preset": "lattice",
        "cores": 1,
    }
