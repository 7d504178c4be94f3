"""The motor watchdog of the robot side: the motors stop when the controller goes quiet.

The bridge feeds it each valid command and asks it, whenever it wakes, whether the silence has
lasted ``timeout`` (100 ms); it fires once per silence, and the next command starts the motors
again.
"""

from drivers.protocol import WATCHDOG_S


class MotorWatchdog:
    """Stops the motors when no valid command has come for ``timeout`` seconds."""

    def __init__(self, timeout: float = WATCHDOG_S) -> None:
        self.timeout = timeout
        self.last_feed: float | None = None
        self.stopped = True
        """Motors start stopped: nothing has been commanded yet."""
        self.trips = 0
        self.tripped_at: float | None = None

    def feed(self, now: float) -> bool:
        """A valid command came at ``now``; True if that restarts stopped motors."""
        self.last_feed = now
        was = self.stopped
        self.stopped = False
        return was

    def deadline(self) -> float | None:
        """When the motors stop if nothing comes, or None if they are stopped already."""
        if self.stopped or self.last_feed is None:
            return None
        return self.last_feed + self.timeout

    def check(self, now: float) -> bool:
        """True if the watchdog fires now (it fires once per silence)."""
        d = self.deadline()
        if d is not None and now >= d:
            self.stopped = True
            self.trips += 1
            self.tripped_at = now
            return True
        return False

    def force_stop(self) -> bool:
        was = not self.stopped
        self.stopped = True
        return was
