"""Constructors of frozen slots dataclasses by position: the records built on every cycle.

The link's decoders, the simulator server and the sensor model build their frozen records
(a frame, a sensor reading, a command) many times a second; :func:`maker` builds them as the
dataclass's ``__init__`` does, without its per-field ``object.__setattr__`` by name.
"""

import dataclasses
from typing import Any


def maker(cls: type) -> Any:
    """A constructor of the frozen dataclass ``cls`` taking its fields in order, setting each
    slot through its descriptor: what the dataclass's ``__init__`` does, without a call of
    ``object.__setattr__`` by name per field (half the cost of building a frame here). The
    instance is the same: equal, same hash, still frozen."""
    names = [f.name for f in dataclasses.fields(cls)]
    if (
        not cls.__dataclass_params__.frozen  # type: ignore[attr-defined]
        or getattr(cls, "__slots__", None) != tuple(names)
        or hasattr(cls, "__post_init__")
    ):
        raise TypeError(f"{cls.__name__}: a frozen slots dataclass without __post_init__")
    ns: dict[str, Any] = {"new": object.__new__, "cls": cls}
    ns.update({f"set_{n}": getattr(cls, n).__set__ for n in names})
    body = "".join(f"    set_{n}(o, {n})\n" for n in names)
    exec(f"def make({', '.join(names)}):\n    o = new(cls)\n{body}    return o\n", ns)
    return ns["make"]
