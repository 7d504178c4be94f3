"""The command log: the drive commands issued, keyed by the moment each takes effect.

A command acts ``command_dead_time`` after it is issued; the world model predicts the robot
through the commands already issued but not yet acting. The log keeps them as rows of floats
for the compiled motion (:mod:`worldmodel.propagate`) to read without conversion, and answers
which command acts at a time with a compiled binary search.
"""

import math

import numpy as np
from numba import njit

from tribots.core.types import DriveCommand
from worldmodel.config import WorldModelConfig

_ROWS = 64
"""Initial capacity of the command log's buffer."""


@njit(cache=True)
def acting(rows: np.ndarray, lo: int, hi: int, t: float) -> int:
    """Index of the last command taking effect at or before ``t`` (``lo - 1`` if none)."""
    # binary search over rows[lo:hi, 0], which is sorted: bisect_right - 1
    a, b = lo, hi
    while a < b:
        m = (a + b) // 2
        if t < rows[m, 0]:
            b = m
        else:
            a = m + 1
    return a - 1


@njit(cache=True)
def segment(
    rows: np.ndarray, lo: int, hi: int, k: int, t: float, t1: float
) -> tuple[float, float, float, bool]:
    """End, ax, ay, brake of the piece of constant command ``k`` starting at ``t``, up to
    ``t1`` (command ``lo - 1``: none has acted yet, zero acceleration)."""
    end = min(rows[k + 1, 0], t1) if k + 1 < hi else t1
    if k < lo:
        return end, 0.0, 0.0, False
    return end, rows[k, 1], rows[k, 2], rows[k, 3] != 0.0


class CommandLog:
    """The commands issued, keyed by the time they take effect (issue time + dead time).

    They are kept as rows ``(t_effect, ax, ay, brake)`` of ``rows[lo:hi]``, sorted by time,
    for the compiled :func:`worldmodel.propagate.propagate` to read without conversion.
    """

    def __init__(self, config: WorldModelConfig) -> None:
        self.cfg = config
        self.rows = np.zeros((min(_ROWS, config.max_commands + 1), 4))
        v_max = config.v_max if config.v_max is not None else math.inf
        self.motion = np.array(
            [v_max, config.a_max, config.ball_decel, config.max_step, config.max_horizon]
        )
        """How the robot moves under the commands: v_max, a_max, ball_decel, max_step and
        max_horizon of the config."""
        self.lo = 0
        self.hi = 0
        self.t_issued = -math.inf
        self.accepted = 0
        self.dropped = 0

    @property
    def t_effect(self) -> list[float]:
        """Times the commands take effect, oldest first."""
        return self.rows[self.lo : self.hi, 0].tolist()

    @property
    def acc(self) -> list[tuple[float, float, bool]]:
        """``(ax, ay, brake)`` of each command, as in :attr:`t_effect`."""
        return [(ax, ay, b != 0.0) for ax, ay, b in self.rows[self.lo : self.hi, 1:].tolist()]

    def add(self, cmd: DriveCommand, t: float) -> bool:
        """Log ``cmd`` issued at ``t``; False (and counted) if it cannot be used."""
        try:
            ax, ay, brake, t = float(cmd.ax), float(cmd.ay), bool(cmd.brake), float(t)
        except (AttributeError, TypeError, ValueError):
            self.dropped += 1
            return False
        if not (math.isfinite(t) and t >= self.t_issued):
            self.dropped += 1
            return False
        if not brake and not (math.isfinite(ax) and math.isfinite(ay)):
            self.dropped += 1
            return False
        if brake:
            ax = ay = 0.0
        a = math.hypot(ax, ay)
        if math.isinf(a):
            # the squares overflowed: scale down first to keep the direction, as the sim does
            m = max(abs(ax), abs(ay))
            ax, ay = ax / m, ay / m
            a = math.hypot(ax, ay)
        if a > self.cfg.a_max:
            ax, ay = ax / a * self.cfg.a_max, ay / a * self.cfg.a_max
        te = t + self.cfg.command_dead_time
        rows, hi = self.rows, self.hi
        if hi > self.lo and te == rows[hi - 1, 0]:
            # two commands in one instant: the later one is what the drive ends up with
            hi -= 1
        elif hi == len(rows):
            rows = self._make_room()
            hi = self.hi
        rows[hi] = (te, ax, ay, 1.0 if brake else 0.0)
        self.hi = hi = hi + 1
        if hi - self.lo > self.cfg.max_commands:
            self.lo += 1
        self.t_issued = t
        self.accepted += 1
        return True

    def _make_room(self) -> np.ndarray:
        # move the live rows to the front, in a buffer twice as large if they fill half of it
        n = self.hi - self.lo
        live = self.rows[self.lo : self.hi].copy()
        if 2 * n > len(self.rows):
            self.rows = np.zeros((2 * len(self.rows), 4))
        self.rows[:n] = live
        self.lo, self.hi = 0, n
        return self.rows

    def forget_before(self, t: float) -> None:
        """Drop commands superseded before ``t``: nothing will be asked about earlier times."""
        k = acting(self.rows, self.lo, self.hi, t)
        if k > self.lo:
            self.lo = k

    def segments(self, t0: float, t1: float) -> list[tuple[float, float, float, bool]]:
        """Pieces ``(duration, ax, ay, brake)`` of constant command covering ``[t0, t1]``."""
        rows, lo, hi = self.rows, self.lo, self.hi
        k = acting(rows, lo, hi, t0)
        out = []
        t = t0
        while t < t1:
            end, ax, ay, brake = segment(rows, lo, hi, k, t, t1)
            out.append((end - t, ax, ay, brake))
            t = end
            k += 1
        return out
