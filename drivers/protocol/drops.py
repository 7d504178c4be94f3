"""How both sides count and log the messages they drop."""

import logging
import time
from collections import Counter

from drivers.protocol.messages import BadMessage


class DropCounter:
    """Counts dropped messages by reason and logs each reason at most once a second.

    A log line names the side, the reason and what was wrong, and the running count, e.g.
    ``bridge: dropped a bad message from controller (range: cmd: 'ax' is nan (numbers must be
    finite)); 3 dropped so far``.
    """

    def __init__(self, side: str, logger: logging.Logger, interval: float = 1.0) -> None:
        self.side = side
        self.log = logger
        self.interval = interval
        self.total = 0
        self.by_reason: Counter[str] = Counter()
        self._last: dict[str, float] = {}
        self._quiet: Counter[str] = Counter()

    def drop(self, err: BadMessage, peer: str = "peer") -> None:
        self.total += 1
        self.by_reason[err.reason] += 1
        now = time.monotonic()
        last = self._last.get(err.reason)
        if last is not None and now - last < self.interval:
            self._quiet[err.reason] += 1
            return
        self._last[err.reason] = now
        more = self._quiet.pop(err.reason, 0)
        extra = f" (+{more} more of this kind since the last line)" if more else ""
        self.log.warning(
            "%s: dropped a bad message from %s (%s: %s); %d dropped so far%s",
            self.side,
            peer,
            err.reason,
            err.detail,
            self.total,
            extra,
        )

    def as_dict(self) -> dict[str, int]:
        return {"total": self.total, **dict(self.by_reason)}
