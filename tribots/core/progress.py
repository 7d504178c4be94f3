"""The progress line of the long jobs (training, experiments, sweeps, scenarios, runs): what it
says, :func:`progress_text` (how far, of what total, how long still at the rate so far), and
how it is shown, :class:`ProgressLine` (on stderr, one line rewritten in place on a terminal,
an occasional plain line otherwise, so that a log or CI does not get thousands). Under
``--quiet`` the commands make none.
"""

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["EVERY_S", "ProgressLine", "clock", "progress_text"]

EVERY_S = 10.0
"""Off a terminal: at most one progress line this often (the first is always shown)."""


def clock(s: float) -> str:
    """Seconds as ``M:SS`` (``H:MM:SS`` from an hour); ``?`` if not finite."""
    if not math.isfinite(s):
        return "?"
    s = max(round(s), 0)
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"


def progress_text(done: int, total: int, elapsed: float, unit: str) -> str:
    """``done/total unit (p%), M:SS elapsed, about M:SS left``: the part of every long job's
    progress line that says how far it is and how long it still takes (at the rate so far)."""
    left = elapsed / done * (total - done) if done > 0 else math.nan
    share = done / total if total > 0 else 1.0
    return (
        f"{done:,}/{total:,} {unit} ({100 * share:.0f}%), {clock(elapsed)} elapsed, "
        f"about {clock(left)} left"
    )


class ProgressLine:
    """Call it with each new line; :meth:`end` when the job is done (ends the line on a
    terminal). ``clock`` and ``tty`` are for tests."""

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        every_s: float = EVERY_S,
        tty: bool | None = None,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.every_s = every_s
        self.tty = self.stream.isatty() if tty is None else tty
        self._last = -float("inf")
        self._open = False
        self._pending: str | None = None

    def __call__(self, line: str) -> None:
        now = self.clock()
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
            self._open = True
        elif now - self._last >= self.every_s:
            self.stream.write(line + "\n")
            self._last = now
            self._pending = None
        else:
            self._pending = line
        self.stream.flush()

    def end(self) -> None:
        """End the job's progress: a newline on a terminal; off one, the last line if it was
        held back (so a log ends with where the job got to)."""
        if self._open:
            self.stream.write("\n")
            self._open = False
        elif self._pending is not None:
            self.stream.write(self._pending + "\n")
            self._pending = None
        self.stream.flush()
