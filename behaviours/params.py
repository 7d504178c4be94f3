"""Checks of the parameters behaviours are configured with (from TOML files, by people).

Each check returns the value as the behaviour keeps it, or raises ``ValueError`` with a
message that names the parameter; the tree loader shows the message with the table it came
from. Angles are in degrees.
"""

import math

__all__ = ["between", "count", "degrees", "is_nonnegative", "nonnegative", "positive", "require"]


def require(cond: bool, what: str) -> None:
    """Raise ``ValueError(what)`` unless ``cond``."""
    if not cond:
        raise ValueError(what)


def positive(name: str, v: float) -> float:
    """A finite number > 0."""
    v = float(v)
    require(math.isfinite(v) and v > 0.0, f"{name} must be a positive number, got {v!r}")
    return v


def is_nonnegative(v: object) -> bool:
    """A finite number >= 0, not a bool (``true`` is no weight)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0


def nonnegative(name: str, v: object) -> float:
    """A finite number >= 0 (not a bool)."""
    require(is_nonnegative(v), f"{name} must be a number >= 0, got {v!r}")
    return float(v)  # type: ignore[arg-type]


def degrees(name: str, v: float, hi: float = 180.0) -> float:
    """An angle in degrees, between 0 and ``hi``."""
    v = float(v)
    require(0.0 <= v <= hi, f"{name} must be between 0 and {hi:g} degrees, got {v!r}")
    return v


def between(name: str, v: float, lo: float, hi: float) -> float:
    """A number in ``[lo, hi]``."""
    require(lo <= float(v) <= hi, f"{name} must be between {lo:g} and {hi:g}, got {v!r}")
    return float(v)


def count(name: str, v: int, lo: int) -> int:
    """An integer (not a bool) of at least ``lo``."""
    require(isinstance(v, int) and not isinstance(v, bool), f"{name} must be an integer, got {v!r}")
    require(v >= lo, f"{name} must be >= {lo}, got {v}")
    return v
