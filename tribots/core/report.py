"""Formatting figures for people and for JSON: percentages, times, NaN as null."""

import math


def finite(o: object) -> object:
    """A copy of ``o`` (nested dicts, lists, tuples) with NaN and infinities as None.

    JSON has no NaN; a missing figure (a mean over no intercepts) is reported as null.
    """
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [finite(v) for v in o]
    return o


def pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f}%"


def seconds(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3f} s"
