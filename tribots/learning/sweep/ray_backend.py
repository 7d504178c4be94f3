"""Runs of a sweep as Ray tasks: on a cluster (``--ray ADDRESS``) or a local instance
(``--ray local``). Ray is an optional extra: ``pip install 'tribots[cluster]'``.

Each task executes one run and returns its record and policy bytes to the driver, which
stores them: the workers need tribots installed, not the driver's folder.
"""

import contextlib
import importlib.util
import logging
from collections.abc import Callable, Iterator
from typing import Any

from tribots.learning.sweep.grid import SweepError
from tribots.learning.sweep.run import execute

INSTALL_HINT = "--ray needs Ray: install tribots[cluster] (pip install -e '.[cluster]')"


def ray_available() -> bool:
    return importlib.util.find_spec("ray") is not None


@contextlib.contextmanager
def ray_session(address: str, workers: int) -> Iterator[None]:
    """Ray initialised for the block: ``address`` is passed to ``ray.init`` (``local`` starts
    a new local instance with ``workers`` CPUs, ``auto`` or ``HOST:PORT`` joins a running
    cluster). A Ray already initialised in this process is used as it is and left running;
    one this block started is shut down at its end, so a sweep's phases share one instance.
    """
    if not ray_available():
        raise SweepError(INSTALL_HINT)
    import ray

    started = not ray.is_initialized()
    if started:
        options: dict = {"include_dashboard": False, "logging_level": logging.WARNING}
        if address == "local":
            options["num_cpus"] = workers
        try:
            ray.init(address=address, **options)
        except (ConnectionError, ValueError) as e:
            raise SweepError(f"--ray {address}: {e}") from None
    try:
        yield
    finally:
        if started:
            ray.shutdown()


def ray_outputs(
    jobs: list[Any], address: str, workers: int, fn: Callable[[Any], Any] = execute
) -> Iterator[Any]:
    """Apply ``fn`` to each job as Ray tasks (one CPU each) and yield each output as it
    finishes, within a :func:`ray_session` of its own unless one is open."""
    with ray_session(address, workers):
        import ray

        task = ray.remote(num_cpus=1)(fn)
        pending = [task.remote(job) for job in jobs]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield ray.get(ready[0])
