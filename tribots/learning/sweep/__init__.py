"""Sweeps: a grid of (experiment × training seed × parameters), each run trained, scored and
kept, resumable, locally or on Ray; the figures over seeds in one CSV and one JSON.

:func:`run_sweep` is what ``tribots sweep`` calls. A run whose record is on disk is not
redone, so a killed sweep run again finishes only the rest, and a sweep grown by seeds or
values runs only what is new.
"""

import contextlib
import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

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
from tribots.learning.sweep.planned import (
    PlannedScore,
    has_planned,
    parse_depths,
    score_planned,
    warm_up_planned,
    with_planned,
)
from tribots.learning.sweep.results import (
    CSV_NAME,
    JSON_NAME,
    summarise,
    table,
    value_text,
    write_results,
)
from tribots.learning.sweep.run import execute, warm_up
from tribots.learning.sweep.stats import INTERVAL
from tribots.learning.sweep.store import (
    load_record,
    policy_path,
    record_path,
    store,
    write_atomic,
)

__all__ = [
    "Run",
    "SweepError",
    "expand",
    "known_parameters",
    "parse_depths",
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
    lookahead: list[int] | None = None,
) -> dict:
    """Execute the runs not yet on disk under ``out``; write and return the summary.

    ``varied`` names the parameters the sweep sets (they label the groups). ``workers``
    local processes (default: the cores), or Ray tasks with ``ray`` an address for
    ``ray.init`` (``local``: a local instance). ``lookahead``: depths at which each run's
    policy is also scored planning ahead (a record that has a depth's score keeps it).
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
    depths = list(lookahead or [])
    with _session(ray, workers):
        _train(todo, out, workers, ray, say, varied or [], skipped)
        _score_planned(runs, out, depths, workers, ray, say)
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
        "lookahead": depths,
        "csv": str(out / CSV_NAME),
        "json": str(out / JSON_NAME),
        "groups": summarise(runs, records, varied or [], depths),
    }
    write_results(out, summary, runs, records)
    return summary


def _train(
    todo: list[Run],
    out: Path,
    workers: int,
    ray: str | None,
    say: Callable[[str], None],
    varied: list[str],
    skipped: int,
) -> None:
    """Train and score the runs not on disk, keeping each as it finishes."""
    if not todo:
        return
    say("sweep: loading the numba kernels (compiled once after an install, then cached)")
    warm_up(todo)
    t_start = time.perf_counter()
    # closing: on an interrupt the workers are stopped now, not when the generator is collected
    with contextlib.closing(_outputs(execute, todo, workers, ray)) as outputs:
        for done, output in enumerate(outputs, 1):
            record = store(out, output.run, output.record, output.policy)
            elapsed = time.perf_counter() - t_start
            left = elapsed / done * (len(todo) - done)
            p = output.run.param_dict
            label = "".join(f" {k}={value_text(p[k])}" for k in varied)
            say(
                f"sweep: {done}/{len(todo)} done ({skipped} skipped): {output.run.experiment}"
                f"{label} seed {output.run.seed} intercept {pct(record.get('intercept'))}; "
                f"{clock(elapsed)} elapsed, about {clock(left)} left"
            )


def _session(ray: str | None, workers: int) -> contextlib.AbstractContextManager:
    """One Ray instance for the sweep's training and planned scores (none locally)."""
    if not ray:
        return contextlib.nullcontext()
    from tribots.learning.sweep.ray_backend import ray_session

    return ray_session(ray, workers)


def _outputs(
    fn: Callable[[Any], Any], jobs: list[Any], workers: int, ray: str | None
) -> Iterator[Any]:
    if ray:
        from tribots.learning.sweep.ray_backend import ray_outputs

        return ray_outputs(jobs, ray, workers, fn)
    return local_outputs(jobs, workers, fn)


def _score_planned(
    runs: list[Run],
    out: Path,
    depths: list[int],
    workers: int,
    ray: str | None,
    say: Callable[[str], None],
) -> None:
    """Score every finished run's policy at each depth its record does not have yet."""
    jobs = []
    for run in runs:
        record = load_record(out, run)
        missing = [k for k in depths if record is not None and not has_planned(record, k)]
        if missing:
            policy = policy_path(out, run).read_bytes()
            jobs += [PlannedScore(run, k, policy) for k in missing]
    if not jobs:
        return
    say(f"sweep: scoring {len(jobs)} policies planning ahead (--lookahead)")
    warm_up_planned(jobs)
    t_start = time.perf_counter()
    with contextlib.closing(_outputs(score_planned, jobs, workers, ray)) as outputs:
        for done, o in enumerate(outputs, 1):
            record = with_planned(load_record(out, o.run) or {}, o.lookahead, o.score)
            write_atomic(record_path(out, o.run), json.dumps(record, indent=2).encode())
            elapsed = time.perf_counter() - t_start
            left = elapsed / done * (len(jobs) - done)
            say(
                f"sweep: planned {done}/{len(jobs)}: {o.run.experiment} seed {o.run.seed} "
                f"depth {o.lookahead} intercept {pct(o.score.get('intercept'))}; "
                f"{clock(elapsed)} elapsed, about {clock(left)} left"
            )
