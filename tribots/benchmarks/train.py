"""Benchmarks of learning: Q-learning transitions per second with the real physics."""

import multiprocessing as mp
import os

from sim.presets import get_preset
from tribots.benchmarks.floor import physics_floor
from tribots.core.planner import HOLD_STEPS
from tribots.learning.train import paper_map, train


def _train_rate(steps: int, seed: int, barrier=None) -> float:
    preset = get_preset("lattice")
    spec = paper_map(preset, "lattice")
    train(preset, spec, 1_000, seed)  # compile (or load the cache) outside the timing
    if barrier is not None:
        barrier.wait()
    r = train(preset, spec, steps, seed, chunk=steps)
    return r.stats["transitions_per_s"]


def _worker(steps: int, seed: int, barrier, queue) -> None:
    queue.put(_train_rate(steps, seed, barrier))


def bench_train(steps: int = 5_000_000) -> dict:
    """Transitions per second of trajectory-mode Q-learning on ``lattice`` (paper lattice map).

    One core: one run. Two cores: two independent runs started together (as
    ``tribots experiment`` runs them), their rates added. Beside them, the bare physics rate of
    the same run (:mod:`tribots.benchmarks.floor`) and the share of it training reaches: a
    transition is 24 physics steps, so 1 M/s needs a floor of at least 24 M steps/s.
    """
    floor = physics_floor()
    one = _train_rate(steps, 1)
    result = {
        "transitions_per_s": one,
        "floor_physics_steps_per_s": floor,
        # a transition is an action held HOLD_STEPS physics steps: the share of the bare rate
        "physics_share_of_floor": one * HOLD_STEPS / floor,
        "preset": "lattice",
        "map": "lattice 17x11x12x12x6, mirrored",
        "mode": "trajectory",
        "steps": steps,
        "seconds_for_25M_steps": 25e6 / one,
    }
    if (os.cpu_count() or 1) >= 2:
        ctx = mp.get_context("spawn")
        barrier = ctx.Barrier(2)
        queue = ctx.Queue()
        procs = [ctx.Process(target=_worker, args=(steps, s, barrier, queue)) for s in (1, 2)]
        for p in procs:
            p.start()
        rates = [queue.get() for _ in procs]
        for p in procs:
            p.join()
        result["transitions_per_s_2_cores"] = sum(rates)
        result["per_run_transitions_per_s_2_cores"] = rates
    return result
