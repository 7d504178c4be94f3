"""Failure isolation: a behaviour hook that raises is a failed check, never a dead controller.

Third-party behaviours raise; a robot must go on driving. Every hook an arbitrator calls on
an option (``invocation``, ``commitment``, ``command``, ``gain_control``, ``lose_control``, a
cost estimator) goes through :meth:`FailureLog.call`: an exception becomes the answer "no"
for that tick with the reason ``raised ValueError: ...``, is counted per behaviour, and the
first traceback of each behaviour goes to the log (python ``logging``, once per behaviour
and log). One log is shared by a whole tree (:func:`share_failures`), and by every tree of a
run when the runner hands the same log to each (``tribots run`` prints the counts).
"""

import logging
from collections import Counter
from collections.abc import Callable
from typing import Any

__all__ = ["FailureLog", "Raised", "raised_reason", "share_failures"]

log = logging.getLogger("behaviours")

MAX_REASON = 160
"""The most characters of an exception's message a trace keeps."""


class Raised:
    """What a guarded call returns when the hook raised; ``reason`` is for the trace."""

    __slots__ = ("reason", "exc")

    def __init__(self, reason: str, exc: BaseException) -> None:
        self.reason = reason
        self.exc = exc

    def __bool__(self) -> bool:  # a raising check answers "no"
        return False

    def __repr__(self) -> str:
        return f"Raised({self.reason!r})"


def raised_reason(exc: BaseException) -> str:
    """``raised ValueError: the message`` (the message cut to :data:`MAX_REASON`)."""
    msg = str(exc)
    if len(msg) > MAX_REASON:
        msg = msg[: MAX_REASON - 3] + "..."
    return f"raised {type(exc).__name__}: {msg}" if msg else f"raised {type(exc).__name__}"


class FailureLog:
    """Exceptions from behaviour hooks, counted per behaviour; the first of each logged."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        """Exceptions per behaviour name."""
        self.hooks: Counter[tuple[str, str]] = Counter()
        """Exceptions per (behaviour, hook)."""
        self._logged: set[str] = set()

    def call(self, name: str, hook: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``, or a :class:`Raised` (falsy) if it raised an ``Exception``."""
        try:
            return fn(*args)
        except Exception as e:  # the point: any exception of a behaviour is contained
            return self.record(name, hook, e)

    def record(self, name: str, hook: str, exc: Exception) -> Raised:
        """Count ``exc`` raised by ``name``'s ``hook``; log its traceback if it is the first."""
        self.counts[name] += 1
        self.hooks[(name, hook)] += 1
        if name not in self._logged:
            self._logged.add(name)
            log.error(
                "behaviour %r raised in %s (treated as a failed check; later exceptions of "
                "this behaviour are only counted)",
                name,
                hook,
                exc_info=(type(exc), exc, exc.__traceback__),
            )
        return Raised(raised_reason(exc), exc)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def share_failures(root: Any, failures: FailureLog) -> None:
    """Make every arbitrator under ``root`` record into ``failures``."""
    for b in root.walk():
        if hasattr(b, "failures"):
            b.failures = failures
