"""Garbage collection paused for a loop that collects at moments of its own.

The control loop, the robot-side bridge and the link's benchmark each turn automatic
collection off while they run and collect the young generations when it costs nothing (after
a command or a frame has gone out, between timed turns): a collection the interpreter starts
in the middle of a cycle is a late command. What exists when the pause begins (start-up, and
a simulator's compiled kernels with it) is frozen, so that no collection walks it again.
"""

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collection_paused(enabled: bool = True, collect_first: bool = False) -> Iterator[None]:
    """Automatic collection off and what exists frozen for the block, then as it was.

    ``enabled=False`` leaves collection alone (a caller's switch); ``collect_first``
    collects everything before freezing (a full collection walks every object: ~0.6 s once
    numba's kernels are loaded, so only where start-up has time for it)."""
    if not enabled:
        yield
        return
    was_on = gc.isenabled()
    if collect_first:
        gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was_on:
            gc.enable()
