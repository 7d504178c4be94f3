"""World states as JSON, to record a situation and replay it to a behaviour tree.

One world state is an object (SI units, world frame)::

    {
      "t": 12.34,
      "robot": {"x": 0.0, "y": 0.0, "heading": 0.0, "vx": 0.5, "vy": 0.0, "omega": 0.0},
      "ball": {"x": 2.0, "y": 0.3, "vx": -1.5, "vy": 0.0},
      "stale": false
    }

``ball`` may be ``null`` (no ball track); ``stale`` and ``info`` (an object) are optional;
numbers may be ``NaN`` (Python's JSON) to record bad estimates. A file holds one such object
or a list of them, in time order (a recording: ``tribots tree --world`` ticks through it).
Covariances are not stored.
"""

import json
import math
from pathlib import Path

from tribots.core.types import BallState, RobotState, WorldState

__all__ = ["WorldFileError", "load_worlds", "world_from_dict", "world_to_dict"]

ROBOT_KEYS = ("x", "y", "heading", "vx", "vy", "omega")
BALL_KEYS = ("x", "y", "vx", "vy")


class WorldFileError(ValueError):
    """A world-state file or object that does not follow the format; says what is wrong."""


def world_to_dict(w: WorldState) -> dict:
    r = w.robot
    d: dict = {
        "t": w.t,
        "robot": {k: getattr(r, k) for k in ROBOT_KEYS},
        "ball": None if w.ball is None else {k: getattr(w.ball, k) for k in BALL_KEYS},
    }
    if w.stale:
        d["stale"] = True
    return d


def _numbers(obj: object, keys: tuple[str, ...], where: str) -> list[float]:
    if not isinstance(obj, dict):
        raise WorldFileError(f"{where} must be an object with {', '.join(keys)}")
    missing = [k for k in keys if k not in obj]
    if missing:
        raise WorldFileError(f"{where} lacks {', '.join(missing)}")
    extra = sorted(set(obj) - set(keys))
    if extra:
        raise WorldFileError(f"{where} has unknown key {extra[0]!r} (keys: {', '.join(keys)})")
    out = []
    for k in keys:
        v = obj[k]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise WorldFileError(f"{where}.{k} must be a number, got {v!r}")
        out.append(float(v))
    return out


def world_from_dict(d: object, where: str = "world") -> WorldState:
    """The WorldState of one JSON object; :class:`WorldFileError` says what is wrong."""
    if not isinstance(d, dict):
        raise WorldFileError(f"{where} must be an object with t, robot and ball")
    extra = sorted(set(d) - {"t", "robot", "ball", "stale", "info"})
    if extra:
        raise WorldFileError(f"{where} has unknown key {extra[0]!r}")
    for k in ("t", "robot", "ball"):
        if k not in d:
            raise WorldFileError(
                f"{where} lacks {k!r}" + (" (null for no ball)" if k == "ball" else "")
            )
    t = d["t"]
    if isinstance(t, bool) or not isinstance(t, int | float) or math.isnan(t):
        raise WorldFileError(f"{where}.t must be a number, got {t!r}")
    robot = RobotState(*_numbers(d["robot"], ROBOT_KEYS, f"{where}.robot"))
    ball = (
        None if d["ball"] is None else BallState(*_numbers(d["ball"], BALL_KEYS, f"{where}.ball"))
    )
    stale = d.get("stale", False)
    if not isinstance(stale, bool):
        raise WorldFileError(f"{where}.stale must be true or false, got {stale!r}")
    info = d.get("info", {})
    if not isinstance(info, dict):
        raise WorldFileError(f"{where}.info must be an object")
    return WorldState(t=float(t), robot=robot, ball=ball, stale=stale, info=dict(info))


def load_worlds(path: str | Path) -> list[WorldState]:
    """The world states of a file: one object, or a list of them in time order."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise WorldFileError(f"{path}: cannot read: {e.strerror or e}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise WorldFileError(f"{path}: not valid JSON: {e}") from None
    items = data if isinstance(data, list) else [data]
    if not items:
        raise WorldFileError(f"{path}: an empty list holds no world state")
    try:
        worlds = [
            world_from_dict(x, f"world[{i}]" if isinstance(data, list) else "world")
            for i, x in enumerate(items)
        ]
    except WorldFileError as e:
        raise WorldFileError(f"{path}: {e}") from None
    for a, b in zip(worlds, worlds[1:], strict=False):
        if b.t < a.t:
            raise WorldFileError(f"{path}: the world states are not in time order ({b.t} < {a.t})")
    return worlds
