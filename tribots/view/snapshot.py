"""What the view shows of one cycle: taken on the loop thread as references only
(:class:`Snapshot`), turned into JSON-able dicts on the server thread (:func:`encode_tick`,
:func:`encode_tree`).

Traces and trees are rendered generically, from ``Trace.to_dict()`` and
``Behaviour.children()``/``kind``/``name``, so new trace keys and arbitrator kinds show
without changes here. Non-finite floats become ``null`` (JSON has no NaN).
"""

import math
from typing import Any, NamedTuple

import numpy as np

__all__ = ["TIMING_WINDOW", "Snapshot", "encode_tick", "encode_tree", "percentile", "plain"]

TIMING_WINDOW = 250
"""Cycles the timing panel's percentiles are over (10 s at 40 ms)."""

SPARK = 100
"""Compute times (the last cycles') sent for the timing strip."""


class Snapshot(NamedTuple):
    """One answered cycle, as references (the loop allocates this tuple and nothing else)."""

    n: int
    """Its number among the publisher's snapshots (0 = the first)."""
    frame: Any
    """The protocol frame (``sensor``, ``truth``) or a bare :class:`SensorFrame`."""
    world: Any
    cmd: Any
    trace: Any
    leaf: str
    root: Any
    """The tree's root behaviour (a new one each episode)."""
    stats: Any
    """The loop's :class:`~tribots.runtime.cycle_stats.CycleStats` (read, never written)."""


def plain(x: Any, depth: int = 0) -> Any:
    """``x`` as JSON-able values: non-finite floats -> None, tuples -> lists, unknown objects
    -> their ``str`` (a trace key added elsewhere still shows)."""
    if x is None or isinstance(x, bool | int | str):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, np.generic):
        return plain(x.item(), depth)
    if depth > 40:
        return str(x)
    if isinstance(x, dict):
        return {str(k): plain(v, depth + 1) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [plain(v, depth + 1) for v in x]
    to_dict = getattr(x, "to_dict", None)
    if callable(to_dict):
        return plain(to_dict(), depth + 1)
    return str(x)


def _xy(p: Any) -> dict[str, Any] | None:
    if p is None:
        return None
    return {"x": plain(float(p[0])), "y": plain(float(p[1]))}


def _pose(p: Any) -> dict[str, Any] | None:
    if p is None:
        return None
    return {"x": plain(float(p[0])), "y": plain(float(p[1])), "heading": plain(float(p[2]))}


def _world(w: Any) -> dict[str, Any] | None:
    if w is None:
        return None
    b = w.ball
    return {
        "t": plain(float(w.t)),
        "robot": _fields(w.robot, ("x", "y", "heading", "vx", "vy")),
        "ball": None if b is None else _fields(b, ("x", "y", "vx", "vy")),
    }


def _fields(obj: Any, names: tuple[str, ...]) -> dict[str, Any]:
    return {k: plain(float(getattr(obj, k))) for k in names}


def _cmd(c: Any) -> dict[str, Any] | None:
    if c is None:
        return None
    face = None if c.face is None else _xy(c.face)
    return {**_fields(c, ("ax", "ay")), "brake": bool(c.brake), "face": face}


def percentile(ordered: list[float], q: float) -> float:
    """``np.percentile``'s default (linear) of a sorted list, without numpy's ~0.1 ms of
    overhead per call: the server thread holds the GIL while it encodes, and the loop
    thread may be waiting for it."""
    k = (len(ordered) - 1) * q / 100.0
    lo = math.floor(k)
    hi = min(lo + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (k - lo)


def _ms(v: float) -> float | None:
    return v * 1e3 if math.isfinite(v) else None


def _timing(st: Any) -> dict[str, Any] | None:
    if st is None:
        return None
    recent = st.compute[-TIMING_WINDOW:]  # seconds, Python floats
    out: dict[str, Any] = {
        "cycles": int(st.timed),
        "overruns": int(st.overruns),
        "window": len(recent),
        "mode": "lockstep" if st.lockstep else "realtime",
        "period_ms": _ms(st.period),
    }
    if len(recent):
        ordered = sorted(recent)
        out["last_ms"] = _ms(recent[-1])
        out["p50_ms"] = _ms(percentile(ordered, 50))
        out["p99_ms"] = _ms(percentile(ordered, 99))
        out["max_ms"] = _ms(ordered[-1])
        out["recent_ms"] = [round(v * 1e3, 3) for v in recent[-SPARK:] if math.isfinite(v)]
    return out


def encode_tick(s: Snapshot, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``tick`` message of a snapshot: the field (true robot and ball when the robot side
    tells them, what the sensors saw, the world model's estimate), the decision, the timing."""
    frame = s.frame
    sensor = getattr(frame, "sensor", frame)
    truth = getattr(frame, "truth", None)
    trace = s.trace
    msg: dict[str, Any] = {
        "type": "tick",
        "n": s.n,
        "frame_seq": int(sensor.seq),
        "t": plain(float(sensor.t)),
        "leaf": s.leaf,
        "path": list(trace.path) if trace is not None else [s.leaf],
        "truth": None
        if truth is None
        else {"robot": _pose(truth.robot), "ball": _xy(truth.ball), "t": plain(float(truth.t))},
        "seen": {"robot": _pose(sensor.robot_pose), "ball": _xy(sensor.ball)},
        "estimate": _world(s.world),
        "cmd": _cmd(s.cmd),
        "trace": plain(trace.to_dict()) if trace is not None else None,
        "timing": _timing(s.stats),
    }
    if extra:
        msg.update(extra)
    return msg


def encode_tree(root: Any) -> dict[str, Any]:
    """The ``tree`` message: every behaviour under ``root`` with its name, kind and
    parameters, from ``children()`` (any arbitrator kind, a plug-in's too)."""

    def node(b: Any, depth: int) -> dict[str, Any]:
        kids = b.children() if depth < 40 else ()
        try:
            from behaviours.display import format_params

            params = format_params(b)
        except Exception:  # noqa: BLE001 - a plug-in's odd parameters: show the tree anyway
            params = ""
        return {
            "name": str(b.name),
            "kind": str(getattr(b, "kind", "") or type(b).__name__),
            "params": params,
            "children": [node(c, depth + 1) for c in kids],
        }

    return {"type": "tree", "root": None if root is None else node(root, 0)}
