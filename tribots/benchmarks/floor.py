"""The numba roofline: how many physics steps of the reference model this machine runs per
second on one core, measured beside a benchmark's own figure in the same run.

These machines' speed varies up to fourfold from hour to hour, so a figure alone says little;
set beside this floor (its ratio) it says how close the code runs to the model's bare cost.
The floor is one state row stepped by :func:`tribots.core.planner.rollout_action` (motion,
orientation controller, touch test: a whole physics step) with the robot driving away from a
ball that has stopped, so that nothing ends the roll-out early.
"""

import time

import numpy as np

from tribots.core.state import BSPEED, BUX, BX, HEADING, RX, STATE_SIZE

FLOOR_STEPS = 2_000_000
"""Steps per measurement: about 0.1 s on a quiet machine."""


def physics_floor(steps: int = FLOOR_STEPS, repeats: int = 3) -> float:
    """Bare physics steps per second on one core: the best of ``repeats`` runs."""
    from tribots.core.planner import rollout_action

    row = np.zeros(STATE_SIZE)
    row[BX], row[BUX], row[BSPEED] = 1.0, 1.0, 0.0  # a still ball 1 m ahead of the robot
    row[RX], row[HEADING] = 0.0, 0.0
    s = row.copy()
    rollout_action(s, -1.0, 0.0, 2.5, 10)  # compile (or load the cache) outside the timing
    best = 0.0
    for _ in range(repeats):
        s[:] = row
        t0 = time.perf_counter()
        rollout_action(s, -1.0, 0.0, 2.5, steps)  # away from the ball: never touches
        best = max(best, steps / (time.perf_counter() - t0))
    return best
