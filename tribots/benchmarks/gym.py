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
    v, s, f = [], [], []
    for _ in range(repeats):
        v.append(vector())
        f.append(physics_floor(repeats=1))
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
        "target_steps_per_s": TARGET_STEPS_PER_S,
        "target_met": max(v) >= TARGET_STEPS_PER_S,
        "preset": "lattice",
        "cores": 1,
    }
