"""The default backend: a pool of local worker processes, one job each at a time."""

from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from tribots.learning.sweep.run import execute


def local_outputs(
    jobs: list[Any], workers: int, fn: Callable[[Any], Any] = execute
) -> Iterator[Any]:
    """Apply ``fn`` (a module-level function: a run's training, a planned score) to each job
    on ``workers`` processes (in this one for a single worker or job) and yield each output
    as it finishes."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield fn(job)
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)))
    try:
        futures = [pool.submit(fn, job) for job in jobs]
        for future in as_completed(futures):
            yield future.result()
    finally:
        # on an error or an interrupt the runs not started are dropped, not waited for
        pool.shutdown(wait=True, cancel_futures=True)
