"""The loop's side of the view: a latest-value slot the control loop writes and the server
reads.

Publishing is one small tuple of references and one attribute store (atomic under the GIL):
no lock, no copy, no encoding, never a wait. The server takes the newest snapshot when it is
ready for one; those it never saw are *superseded* and counted, never queued. The tree's
objects must not change a trace after its tick (each tick makes a new one).
"""

from typing import Any

from tribots.view.snapshot import Snapshot

__all__ = ["Publisher"]


class Publisher:
    """A ``ControlLoop`` observer (``observer=Publisher()``); :meth:`take` on the server's side."""

    def __init__(self) -> None:
        self.enabled = True
        """False: cycles are not published (a run can pause its view)."""
        self.published = 0
        """Snapshots put into the slot (loop thread only)."""
        self.taken = 0
        """Snapshots the server took (server thread only)."""
        self.superseded = 0
        """Snapshots overwritten before the server took them (server thread only)."""
        self._slot: Snapshot | None = None
        self._last_n = -1

    def __call__(self, frame: Any, world: Any, cmd: Any, loop: Any) -> None:
        """The loop's call after an answered cycle (``ControlLoop.observer``)."""
        if not self.enabled:
            return
        ctl = loop.controller
        ticker = getattr(ctl, "ticker", None)
        self._slot = Snapshot(
            self.published,
            frame,
            world,
            cmd,
            getattr(ticker, "trace", None),
            ctl.leaf,
            getattr(ctl, "tree", None),
            loop.stats,
        )
        self.published += 1

    def take(self) -> Snapshot | None:
        """The newest snapshot if the server has not had it yet, else None."""
        s = self._slot
        if s is None or s.n == self._last_n:
            return None
        self.superseded += s.n - self._last_n - 1
        self._last_n = s.n
        self.taken += 1
        return s

    def counts(self) -> dict[str, int]:
        return {"published": self.published, "taken": self.taken, "superseded": self.superseded}
