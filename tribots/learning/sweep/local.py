"""The default backend: a pool of local worker processes, one run each at a time."""

from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed

from tribots.learning.sweep.grid import Run
from tribots.learning.sweep.run import RunOutput, execute


def local_outputs(runs: list[Run], workers: int) -> Iterator[RunOutput]:
    """Execute ``runs`` on ``workers`` processes (in this one for a single worker or run) and
    yield each output as it finishes."""
    if workers <= 1 or len(runs) <= 1:
        for run in runs:
            yield execute(run)
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(runs)))
    try:
        futures = [pool.submit(execute, run) for run in runs]
        for future in as_completed(futures):
            yield future.result()
    finally:
        # on an error or an interrupt the runs not started are dropped, not waited for
        pool.shutdown(wait=True, cancel_futures=True)
