"""Sweeps: a grid of (experiment × training seed × parameters), each run trained, scored and
kept, resumable, locally or on Ray; the figures over seeds in one CSV and one JSON.

:func:`run_sweep` is what ``tribots sweep`` calls. A run whose record is on disk is not
redone, so a killed sweep run again finishes only the rest, and a sweep grown by seeds or
values runs only what is new.
"""

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

from tribots.core.progress import clock
from tribots.core.report import pct
from tribots.learning.sweep.grid import (
    Run,
    SweepError,
    expand,
    known_parameters,
    parse_experiments,
    parse_seeds,
    parse_sets,
)
from tribots.learning.sweep.local import local_outputs
from tribots.learning.sweep.results import (
    CSV_NAME,
    JSON_NAME,
    summarise,
    table,
    value_text,
    write_results,
)
from tribots.learning.sweep.run import warm_up
from tribots.learning.sweep.stats import INTERVAL
from tribots.learning.sweep.store import load_record, store

__all__ = [
    "Run",
    "SweepError",
    "expand",
    "known_parameters",
    "parse_experiments",
    "parse_seeds",
    "parse_sets",
    "run_sweep",
    "table",
]


def run_sweep(
    runs: list[Run],
    out: str | Path,
    varied: list[str] | None = None,
    workers: int | None = None,
    ray: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Execute the runs not yet on disk under ``out``; write and return the summary.

    ``varied`` names the parameters the sweep sets (they label the groups). ``workers``
    local processes (default: the cores), or Ray tasks with ``ray`` an address for
    ``ray.init`` (``local``: a local instance).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise SweepError(f"workers must be >= 1, got {workers}")
    t0 = time.perf_counter()
    todo = [r for r in runs if load_record(out, r) is None]
    skipped = len(runs) - len(todo)
    backend = f"Ray at {ray}" if ray else f"{min(workers, max(len(todo), 1))} local worker(s)"
    say = progress or (lambda line: None)
    say(
        f"sweep: {len(runs)} runs, {skipped} already done (skipped), "
        f"{len(todo)} to run on {backend}"
    )
    if todo:
        say("sweep: loading the numba kernels (compiled once after an install, then cached)")
        warm_up(todo)
    if ray:
        from tribots.learning.sweep.ray_backend import ray_outputs

        outputs = ray_outputs(todo, ray, workers)
    else:
        outputs = local_outputs(todo, workers)
    t_start = time.perf_counter()
    # closing: on an interrupt the workers are stopped now, not when the generator is collected
    with contextlib.closing(outputs):
        for done, output in enumerate(outputs, 1):
            record = store(out, output.run, output.record, output.policy)
            elapsed = time.perf_counter() - t_start
            left = elapsed / done * (len(todo) - done)
            p = output.run.param_dict
            label = "".join(f" {k}={value_text(p[k])}" for k in varied or [])
            say(
                f"sweep: {done}/{len(todo)} done ({skipped} skipped): {output.run.experiment}"
                f"{label} seed {output.run.seed} intercept {pct(record.get('intercept'))}; "
                f"{clock(elapsed)} elapsed, about {clock(left)} left"
            )
    records = []
    for run in runs:
        record = load_record(out, run)
        if record is None:  # not possible unless the folder is changed under the sweep
            raise SweepError(f"the record of {run.experiment} seed {run.seed} is missing")
        records.append(record)
    summary = {
        "out": str(out),
        "runs": len(runs),
        "ran": len(todo),
        "skipped": skipped,
        "backend": backend,
        "seconds": time.perf_counter() - t0,
        "interval": INTERVAL,
        "csv": str(out / CSV_NAME),
        "json": str(out / JSON_NAME),
        "groups": summarise(runs, records, varied or []),
    }
    write_results(out, summary, runs, records)
    return summary
