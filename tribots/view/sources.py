"""Where the view's messages come from: a live run (:class:`LiveSource`, the publisher's
newest snapshot each send) or a recorded one (:class:`ReplaySource`, any cycle on request).

Both run on the server's thread and encode there; a message is encoded once and sent to
every client as the same text.
"""

import json
from typing import Any

from tribots.view.publisher import Publisher
from tribots.view.snapshot import Snapshot, encode_tick, encode_tree

__all__ = ["LiveSource", "ReplaySource", "dumps"]


def dumps(msg: dict[str, Any]) -> str:
    """Compact JSON, never NaN (the encoders already made non-finite numbers null)."""
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


class LiveSource:
    """The newest snapshot of a running loop; the tree again when its structure changed."""

    replay = False

    def __init__(self, publisher: Publisher, info: dict[str, Any] | None = None) -> None:
        self.publisher = publisher
        self.info = dict(info or {})
        """Shown in the page's header (what runs, against what)."""
        self._root: Any = None
        self._tree_text: str | None = None
        self._tick_text: str | None = None

    def poll(self, extra: dict[str, Any]) -> list[tuple[str, str]]:
        """(type, text) messages for every client: nothing if no new cycle was published."""
        s = self.publisher.take()
        if s is None:
            return []
        out = []
        if s.root is not self._root:
            self._root = s.root
            text = dumps({**encode_tree(s.root), "info": self.info})
            if text != self._tree_text:  # a new episode's tree is usually the same tree
                self._tree_text = text
                out.append(("tree", text))
        self._tick_text = dumps(encode_tick(s, {"view": {**extra, **self.publisher.counts()}}))
        out.append(("tick", self._tick_text))
        return out

    def hello(self) -> list[tuple[str, str]]:
        """What a client that just connected gets first."""
        out = [("tree", self._tree_text or dumps({**encode_tree(None), "info": self.info}))]
        if self._tick_text is not None:
            out.append(("tick", self._tick_text))
        return out

    def request(self, msg: Any) -> list[tuple[str, str]]:
        return []


class ReplaySource:
    """The cycles of a recorded run: the page's slider asks for one (``{"seek": i}``)."""

    replay = True

    def __init__(
        self,
        snapshots: list[Snapshot],
        info: dict[str, Any] | None = None,
        recorded: list[dict[str, Any] | None] | None = None,
    ) -> None:
        if not snapshots:
            raise ValueError("nothing to show: the log has no answered frames")
        self.snapshots = snapshots
        self.recorded = recorded
        """Per snapshot, what the log's own records said (its decision record), if any."""
        self.info = dict(info or {})

    def poll(self, extra: dict[str, Any]) -> list[tuple[str, str]]:
        return []

    def tick(self, i: int) -> str:
        s = self.snapshots[i]
        extra: dict[str, Any] = {"index": i}
        if self.recorded is not None and self.recorded[i] is not None:
            extra["recorded"] = self.recorded[i]
        return dumps(encode_tick(s, extra))

    def hello(self) -> list[tuple[str, str]]:
        ss = self.snapshots
        meta = {
            "type": "replay",
            "frames": len(ss),
            "t": [ss[0].frame.sensor.t, ss[-1].frame.sensor.t],
            "episodes": [i for i, s in enumerate(ss) if i == 0 or s.root is not ss[i - 1].root],
        }
        return [
            ("tree", dumps({**encode_tree(ss[0].root), "info": self.info})),
            ("replay", dumps(meta)),
            ("tick", self.tick(0)),
        ]

    def request(self, msg: Any) -> list[tuple[str, str]]:
        """A client's message: ``{"seek": i}`` -> that cycle (its tree first if it differs)."""
        if not isinstance(msg, dict) or type(msg.get("seek")) is not int:
            return []
        i = min(max(msg["seek"], 0), len(self.snapshots) - 1)
        return [("tick", self.tick(i))]
