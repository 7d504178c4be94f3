"""Benchmark of the batch physics: physics steps per second on one core."""

import time

import numpy as np

from sim.batch import BatchSim
from sim.cases import make_cases
from sim.presets import get_preset


def bench_sim(episodes: int = 20_000, repeats: int = 3, seed: int = 1) -> dict:
    """Time ``BatchSim.step`` on ``lattice`` cases under random constant-magnitude commands.

    Only the stepping is timed (commands are drawn beforehand); the figure is the best of
    ``repeats`` runs, in physics steps of running episodes per second, on one core.
    """
    preset = get_preset("lattice")
    cases = make_cases(preset, episodes, seed)
    rng = np.random.default_rng(seed)
    cycles = preset.max_steps // 4
    angles = rng.uniform(-np.pi, np.pi, (cycles, episodes))
    commands = 4.0 * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    BatchSim(preset, cases[:2]).step(commands[0, :2])  # compile outside the timing
    best = None
    for _ in range(repeats):
        sim = BatchSim(preset, cases)
        t0 = time.perf_counter()
        while not sim.done:
            sim.step(commands[sim.cycle])
        dt = time.perf_counter() - t0
        steps = int((sim.end_step + 1).sum())
        rate = steps / dt
        if best is None or rate > best["steps_per_s"]:
            best = {"steps_per_s": rate, "physics_steps": steps, "seconds": dt}
    assert best is not None
    best.update({"episodes": episodes, "preset": preset.name, "cores": 1})
    return best
