"""What waits to go to one browser: at most one message of each type (``tree``, ``replay``,
``tick``), the newest. A client that reads slower than the server sends loses the older
messages (counted in ``dropped``) instead of making anything queue, and the ``tree`` a tick
depends on is never pushed out by the tick."""

import asyncio

__all__ = ["ORDER", "Outbox"]

ORDER = ("tree", "replay", "tick")
"""Types in the order they are sent when several wait."""


class Outbox:
    """Latest message per type for one client; :meth:`get` waits for the next one."""

    def __init__(self) -> None:
        self._pending: dict[str, str] = {}
        self._ready = asyncio.Event()
        self.dropped = 0
        """Messages replaced by a newer one of the same type before they were sent."""
        self.offered = 0

    def offer(self, kind: str, text: str) -> None:
        if kind not in ORDER:
            raise ValueError(f"unknown message type {kind!r}")
        if kind in self._pending:
            self.dropped += 1
        self._pending[kind] = text
        self.offered += 1
        self._ready.set()

    def __len__(self) -> int:
        return len(self._pending)

    def pop(self) -> str | None:
        """The next message to send, or None."""
        for kind in ORDER:
            if kind in self._pending:
                text = self._pending.pop(kind)
                if not self._pending:
                    self._ready.clear()
                return text
        self._ready.clear()
        return None

    async def get(self) -> str:
        while True:
            text = self.pop()
            if text is not None:
                return text
            await self._ready.wait()
