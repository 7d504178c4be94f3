"""Validation: typed, range-checked access to the fields of a decoded message map.

Every check raises :class:`BadMessage` with a reason and what was wrong; nothing else.
"""

import math
from typing import Any

from drivers.protocol.messages import MAX_LIST, MAX_NAME, BadMessage


def type_name(x: object) -> str:
    if x is None:
        return "nil"
    return {
        dict: "a map",
        list: "an array",
        str: "a string",
        bytes: "binary",
        bool: "a bool",
        int: "an integer",
        float: "a float",
    }.get(type(x), type(x).__name__)


class Fields:
    """Typed, range-checked access to the fields of one message map."""

    __slots__ = ("d", "where")

    def __init__(self, d: dict[str, Any], where: str) -> None:
        self.d = d
        self.where = where

    def _get(self, key: str, required: bool) -> Any:
        if key not in self.d:
            if required:
                raise BadMessage("field", f"{self.where}: '{key}' is missing")
            return None
        return self.d[key]

    def integer(self, key: str, lo: int, hi: int, required: bool = True, default: int = 0) -> int:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, int) or isinstance(x, bool):
            raise BadMessage("field", f"{self.where}: '{key}' is {type_name(x)}, not an integer")
        if not lo <= x <= hi:
            raise BadMessage("range", f"{self.where}: '{key}' = {x} is outside [{lo}, {hi}]")
        return x

    def number(
        self, key: str, lo: float, hi: float, required: bool = True, default: float = 0.0
    ) -> float:
        x = self._get(key, required)
        if x is None and not required:
            return default
        return number(x, f"{self.where}: '{key}'", lo, hi)

    def boolean(self, key: str, required: bool = True, default: bool = False) -> bool:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, bool):
            raise BadMessage("field", f"{self.where}: '{key}' is {type_name(x)}, not a bool")
        return x

    def string(
        self,
        key: str,
        choices: tuple[str, ...] | None = None,
        max_len: int = MAX_NAME,
        required: bool = True,
        default: str = "",
    ) -> str:
        x = self._get(key, required)
        if x is None and not required:
            return default
        if not isinstance(x, str):
            raise BadMessage("field", f"{self.where}: '{key}' is {type_name(x)}, not a string")
        if len(x.encode()) > max_len:
            raise BadMessage("range", f"{self.where}: '{key}' is longer than {max_len} bytes")
        if choices is not None and x not in choices:
            raise BadMessage("range", f"{self.where}: '{key}' = {x!r:.40} is not one of {choices}")
        return x

    def vector(
        self, key: str, bounds: tuple[float, ...], nullable: bool, required: bool = True
    ) -> tuple[float, ...] | None:
        """An array of len(bounds) numbers, element i within +-bounds[i]; or nil if nullable."""
        x = self._get(key, required)
        if x is None:
            if nullable or not required:
                return None
            raise BadMessage("field", f"{self.where}: '{key}' is nil")
        if not isinstance(x, list):
            raise BadMessage("field", f"{self.where}: '{key}' is {type_name(x)}, not an array")
        if len(x) != len(bounds):
            raise BadMessage(
                "field", f"{self.where}: '{key}' has {len(x)} elements, not {len(bounds)}"
            )
        return tuple(
            number(e, f"{self.where}: '{key}'[{i}]", -b, b)
            for i, (e, b) in enumerate(zip(x, bounds, strict=True))
        )

    def sub(self, key: str, required: bool = False) -> "Fields | None":
        x = self._get(key, required)
        if x is None:
            return None
        if not isinstance(x, dict):
            raise BadMessage("field", f"{self.where}: '{key}' is {type_name(x)}, not a map")
        for k in x:
            if not isinstance(k, str):
                raise BadMessage("structure", f"{self.where}.{key}: a key is not a string")
        return Fields(x, f"{self.where}.{key}")

    def int_list(self, key: str, lo: int, hi: int) -> tuple[int, ...]:
        x = self._get(key, True)
        if not isinstance(x, list) or not 1 <= len(x) <= MAX_LIST:
            raise BadMessage(
                "field", f"{self.where}: '{key}' must be an array of 1..{MAX_LIST} integers"
            )
        out = []
        for e in x:
            if not isinstance(e, int) or isinstance(e, bool) or not lo <= e <= hi:
                raise BadMessage(
                    "field", f"{self.where}: '{key}' holds {e!r:.20}, not an integer in range"
                )
            out.append(e)
        return tuple(out)

    def str_list(self, key: str, max_len: int = 32) -> tuple[str, ...]:
        x = self._get(key, True)
        if not isinstance(x, list) or len(x) > MAX_LIST:
            raise BadMessage("field", f"{self.where}: '{key}' must be an array of <= 16 strings")
        for e in x:
            if not isinstance(e, str) or len(e.encode()) > max_len:
                raise BadMessage("field", f"{self.where}: '{key}' holds a bad entry {e!r:.20}")
        return tuple(x)


def number(x: object, what: str, lo: float, hi: float) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise BadMessage("field", f"{what} is {type_name(x)}, not a number")
    if isinstance(x, int):
        if not lo <= x <= hi:
            raise BadMessage("range", f"{what} = {x} is outside [{lo:g}, {hi:g}]")
        return float(x)
    if not math.isfinite(x):
        raise BadMessage("range", f"{what} is {x} (numbers must be finite)")
    if not lo <= x <= hi:
        raise BadMessage("range", f"{what} = {x:g} is outside [{lo:g}, {hi:g}]")
    return x
