"""The ``decision`` record the control loop writes after each answered frame: which behaviour
is in control and, at a change, why (the format: :mod:`tribots.logs.decision`, which reads
it; ``docs/protocol.md`` §12)."""

from typing import Any

__all__ = ["decision_message"]


def decision_message(trace: Any, leaf: str, frame_seq: int) -> dict[str, Any]:
    """The ``m`` of a decision record for a tick's ``trace`` (a :class:`behaviours.base.Trace`
    or None) and its ``leaf``."""
    m: dict[str, Any] = {"frame_seq": int(frame_seq), "leaf": str(leaf), "event": "kept"}
    if trace is None:
        return m
    changed = None
    for tr in trace.levels():
        if tr.event != "kept":
            changed = tr
    if changed is not None:
        m["event"] = changed.event
        m["node"] = changed.node
        reason = changed.reason
        for p in changed.passed:  # why the option before let go (its commitment failed ...)
            if p.name == changed.previous and changed.previous != changed.chosen:
                reason += f"; {p.name}: {p.reason}"
        m["reason"] = reason
        if changed.previous:
            m["previous"] = changed.previous
        m["path"] = list(trace.path)
    return m
