"""Absolute deadlines of a periodic loop: cycle k is due at ``t0 + k * period``.

Each deadline is computed from ``t0``, never added up from sleeps, so nothing drifts; a cycle
that runs past the next deadlines skips them rather than making them up, so late cycles never
pile up.
"""

import math


class Deadlines:
    """Absolute deadlines ``t_k = t0 + k * period``; :meth:`advance` skips the missed ones."""

    def __init__(self, period: float, t0: float) -> None:
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self.period = period
        self.t0 = t0
        self.k = 0

    def at(self, k: int) -> float:
        return self.t0 + k * self.period

    @property
    def next(self) -> float:
        """The deadline of the cycle to run next."""
        return self.at(self.k)

    def advance(self, now: float) -> int:
        """The cycle of deadline ``k`` ended at ``now``: move to the next deadline still
        ahead. Returns how many deadlines were skipped (0 unless the cycle overran)."""
        k = self.k + 1
        skipped = 0
        if self.at(k) <= now:
            k_ahead = math.floor((now - self.t0) / self.period) + 1
            while self.at(k_ahead) <= now:  # rounding at an exact multiple
                k_ahead += 1
            skipped = k_ahead - k
            k = k_ahead
        self.k = k
        return skipped
