"""The ``decision`` record: which behaviour was in control after each cycle, and why it changed.

One record per answered frame, written by the control loop when the link has a recorder::

    {"k": "decision", "t": ..., "m": {"frame_seq": 17, "leaf": "intercept", "event": "kept"}}

On a change (``event`` ``switched``, ``started`` or ``none`` at some level of the tree) the
record also holds ``reason`` and ``node`` (the arbitrator that changed its mind, the deepest
one that did) and ``path`` (root to leaf), so that a timeline can say why each switch happened
without the tree. Logs written before this record existed simply have none. The record is
written by :func:`tribots.runtime.decision_record.decision_message`; this module reads it.
"""

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = ["Switch", "switches"]


@dataclass(frozen=True)
class Switch:
    """A change of the behaviour in control, as the log's decision records tell it."""

    t: float
    """Record time (controller monotonic s)."""
    frame_seq: int
    leaf: str
    previous: str | None
    """The leaf in control before (None at the first decision or after a reset)."""
    event: str
    """``switched``, ``started`` or ``none`` (the arbitrator that changed: ``node``)."""
    node: str
    reason: str
    decision: int = -1
    """Its place among the log's decision records (0 = the first)."""


def switches(records: Iterable[dict[str, Any]]) -> list[Switch]:
    """Every switch in ``records`` (a log's, in order): a decision whose event is not ``kept``
    or whose leaf differs from the one before. A ``reset`` record starts afresh (the next
    decision's ``previous`` is None)."""
    out: list[Switch] = []
    prev: str | None = None
    n = -1
    for rec in records:
        kind = rec.get("k")
        if kind == "reset":
            prev = None
            continue
        m = rec.get("m")
        if kind != "decision" or not isinstance(m, dict):
            continue
        n += 1
        leaf = str(m.get("leaf", ""))
        event = str(m.get("event", "kept"))
        if event != "kept" or leaf != prev:
            t = rec.get("t")
            out.append(
                Switch(
                    float(t) if isinstance(t, int | float) else float("nan"),
                    int(m.get("frame_seq", -1)),
                    leaf,
                    prev,
                    event if event != "kept" else "switched",
                    str(m.get("node", "")),
                    str(m.get("reason", "")),
                    n,
                )
            )
        prev = leaf
    return out
