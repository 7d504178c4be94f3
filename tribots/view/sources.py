"""Where the view's messages come from: a live run (:class:`LiveSource`, the publisher's
newest snapshot each send) or a recorded one (:class:`ReplaySource`, any cycle on request).

Both run on the server's thread and encode there; a message is encoded once and sent to
every client as the same text. ``hello`` and ``request`` get the client's own ``session``
(a dict the server keeps per connection): what that client was last sent.
"""

import json
from typing import Any

from tribots.view.publisher import Publisher
from tribots.view.snapshot import Snapshot, encode_tick, encode_tree

__all__ = ["LiveSource", "ReplaySource", "dumps", "seek_index"]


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

    def hello(self, session: dict[str, Any] | None = None) -> list[tuple[str, str]]:
        """What a client that just connected gets first."""
        out = [("tree", self._tree_text or dumps({**encode_tree(None), "info": self.info}))]
        if self._tick_text is not None:
            out.append(("tick", self._tick_text))
        return out

    def request(self, msg: Any, session: dict[str, Any] | None = None) -> list[tuple[str, str]]:
        """Nothing: a live view takes no requests (each one is counted as bad)."""
        return []

    def counts(self) -> dict[str, int]:
        return {}


def seek_index(msg: Any, frames: int) -> tuple[int, bool] | None:
    """The cycle a ``{"seek": i}`` message asks for, clamped to ``[0, frames)``, and whether
    it had to be; None for anything else (a float, a bool, a string, another message)."""
    if not isinstance(msg, dict) or type(msg.get("seek")) is not int:
        return None
    want = msg["seek"]
    i = min(max(want, 0), frames - 1)
    return i, i != want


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
        self.seeks = 0
        """Seeks answered (those out of range among them: ``clamped``)."""
        self.clamped = 0
        self._trees: dict[int, str] = {}

    def poll(self, extra: dict[str, Any]) -> list[tuple[str, str]]:
        return []

    def tick(self, i: int) -> str:
        s = self.snapshots[i]
        extra: dict[str, Any] = {"index": i}
        if self.recorded is not None and self.recorded[i] is not None:
            extra["recorded"] = self.recorded[i]
        return dumps(encode_tick(s, extra))

    def tree(self, root: Any) -> str:
        """The ``tree`` message of an episode's tree (encoded once per tree)."""
        text = self._trees.get(id(root))
        if text is None:
            text = self._trees[id(root)] = dumps({**encode_tree(root), "info": self.info})
        return text

    def hello(self, session: dict[str, Any] | None = None) -> list[tuple[str, str]]:
        ss = self.snapshots
        meta = {
            "type": "replay",
            "frames": len(ss),
            "t": [ss[0].frame.sensor.t, ss[-1].frame.sensor.t],
            "episodes": [i for i, s in enumerate(ss) if i == 0 or s.root is not ss[i - 1].root],
        }
        if session is not None:
            session["root"] = ss[0].root
        return [("tree", self.tree(ss[0].root)), ("replay", dumps(meta)), ("tick", self.tick(0))]

    def request(self, msg: Any, session: dict[str, Any] | None = None) -> list[tuple[str, str]]:
        """A client's message: ``{"seek": i}`` -> that cycle, its episode's tree first if the
        client was last sent another; nothing for anything else (the server counts it)."""
        got = seek_index(msg, len(self.snapshots))
        if got is None:
            return []
        i, clamped = got
        self.seeks += 1
        self.clamped += clamped
        out = []
        root = self.snapshots[i].root
        if session is not None and session.get("root") is not root:
            session["root"] = root
            out.append(("tree", self.tree(root)))
        out.append(("tick", self.tick(i)))
        return out

    def counts(self) -> dict[str, int]:
        return {"seeks": self.seeks, "seeks_clamped": self.clamped}
