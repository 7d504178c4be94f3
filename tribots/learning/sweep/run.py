"""One run of a sweep: train one map with one seed, score its final greedy policy, and hand
back the record and the policy file's bytes.

The run returns bytes instead of writing files so that it can execute anywhere (a local
worker process or a Ray task on another machine); the sweep's driver stores what it gets.
"""

import dataclasses
import os
import platform
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from sim.presets import get_preset
from sim.scoring import score_policy
from tribots import __version__
from tribots.core.policyfile import PolicyFile, save_policy
from tribots.core.report import finite
from tribots.learning.sweep.grid import Run, run_map, trainer_parameters
from tribots.learning.train import train

FIGURES = ("intercept", "contact", "mean_time", "train_seconds")
"""The figures a sweep reports over seeds, as a run's record names them."""


@dataclass
class RunOutput:
    """What a run hands back: its record (JSON-ready) and its policy file as bytes."""

    run: Run
    record: dict
    policy: bytes


def execute(run: Run) -> RunOutput:
    """Train, score on the run's test set, and return the record and the policy bytes."""
    p = run.param_dict
    preset = get_preset(str(p["preset"]))
    spec = run_map(p)
    config = {k: p[k] for k in trainer_parameters()}
    t0 = time.perf_counter()
    result = train(
        preset,
        spec,
        int(p["steps"]),
        run.seed,
        mode=str(p["mode"]),
        compensate=bool(p["compensate"]),
        **config,
    )
    name = f"{run.experiment}-seed{run.seed}"
    score = score_policy(result.policy(name), preset, run.cases, run.test_seed)
    meta = {
        "name": name,
        "steps": int(p["steps"]),
        "seed": run.seed,
        "mode": p["mode"],
        "sizes": list(spec.sizes),
        "experiment": run.experiment,
        "sweep_group": run.group,
    }
    policy = _policy_bytes(
        PolicyFile(result.qmap, spec.mirror, preset.name, meta, result.compensate)
    )
    s = score.to_dict()
    record = {
        "experiment": run.experiment,
        "group": run.group,
        "seed": run.seed,
        "params": p,
        "cases": run.cases,
        "test_seed": run.test_seed,
        "intercept": s["intercept"],
        "contact": s["contact"],
        "mean_time": s["mean_time"],
        "train_seconds": result.seconds,
        "transitions_per_s": result.stats["transitions_per_s"],
        "score": s,
        "train_stats": result.stats,
        "run_seconds": time.perf_counter() - t0,
        "host": platform.node(),
        "pid": os.getpid(),
        "code_version": __version__,
    }
    return RunOutput(run, finite(record), policy)


def _policy_bytes(pf: PolicyFile) -> bytes:
    """The policy file's bytes, through the one writer the format has."""
    with tempfile.TemporaryDirectory(prefix="tribots-sweep-") as tmp:
        path = Path(tmp) / "run.policy"
        save_policy(path, pf)
        return path.read_bytes()


def warm_up(runs: list[Run]) -> None:
    """Compile or load the numba kernels once per kind of run, before workers start, so
    that they find them in the on-disk cache instead of each compiling them again."""
    seen: set[tuple] = set()
    for run in runs:
        p = run.param_dict
        kind = (p["preset"], p["map"], p["mode"], p["compensate"], p["mirror"])
        if kind not in seen:
            seen.add(kind)
            params = {**p, "steps": 1}
            execute(dataclasses.replace(run, params=tuple(sorted(params.items())), cases=1))
