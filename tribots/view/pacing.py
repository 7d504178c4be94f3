"""How often the server sends: at most once per ``period``, on an absolute schedule (a late
send does not make the next one early twice over). The clock is injectable, so the limit is
tested on a fake clock."""

import time
from collections.abc import Callable

__all__ = ["Pacer"]


class Pacer:
    """``due()`` is True at most once per ``period`` of ``clock``."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        self.period = period
        self.clock = clock
        self.next = clock()

    def wait(self) -> float:
        """Seconds until the next send is due (0 if it is)."""
        return max(0.0, self.next - self.clock())

    def due(self) -> bool:
        """Whether a send is due now; if so the next one is a period later (or, after a
        stall, a period from now: missed sends are not made up)."""
        now = self.clock()
        if now < self.next:
            return False
        self.next += self.period
        if self.next <= now:
            self.next = now + self.period
        return True
