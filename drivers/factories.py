"""``MODULE:FACTORY`` on a command line to the callable it names (a backend, a controller step).

Bridges take their backend this way and ``tribots drive`` and ``tribots replay`` their
controller step; the factory is called with no arguments, so each run starts fresh.
"""

import importlib
from collections.abc import Callable
from typing import Any


def load_factory(spec: str, what: str = "factory") -> Callable[..., Any]:
    """The callable ``MODULE:ATTR`` names (``ATTR`` may be dotted); ``ValueError`` saying
    which ``what`` could not be loaded, and why."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"{what} must be MODULE:FACTORY, got {spec!r}")
    try:
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"cannot load {what} {spec!r}: {e}") from None
    if not callable(obj):
        raise ValueError(f"{what} {spec!r} is not callable")
    return obj
