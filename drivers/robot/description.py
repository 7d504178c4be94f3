"""The robot description file, ``robot.toml``: one robot's geometry, limits, delays, watchdog and
motor-board connection, schema-checked into a frozen :class:`RobotDescription`.

``examples/robot.toml`` is a commented example with every key. Both ends of the link read it:
``tribots run --robot FILE`` (the controller's speed limit and the delays its world model
compensates) and ``python -m drivers.robot --robot FILE`` (the motor watchdog, and the
kinematics, limits and board connection of a backend factory that takes ``robot``).

Every mistake is one :class:`RobotFileError` line naming the file and the field, as the tree
files' errors do: ``robot.toml: wheels.angles_deg: ...``.
"""

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.robot.hardware import ThreeWheelKinematics

__all__ = ["BoardConnection", "RobotDescription", "RobotFileError", "load_robot", "loads_robot"]

MAX_ROBOT_BYTES = 64 * 1024
"""The largest robot file read (the example is under 4 kB)."""


class RobotFileError(ValueError):
    """A robot file that cannot be used; the message (one line) names the file and the field."""


@dataclass(frozen=True)
class BoardConnection:
    """Where the motor board is and how to talk to it (:mod:`drivers.robot.serialboard`)."""

    port: str
    baud: int = 115200
    reply_timeout_s: float = 0.02
    """How long to wait for the board's reply to one request."""
    stop_after_s: float = 0.15
    """The board's own timeout: it stops the wheels when no set-point has come for this long."""
    hello_timeout_s: float = 0.5
    """How long to wait for the board's answer to the version query after opening the port (a
    board that resets when the port opens, as many USB boards do, needs its boot time)."""


@dataclass(frozen=True)
class RobotDescription:
    """A checked ``robot.toml``."""

    name: str
    kinematics: ThreeWheelKinematics
    wheel_speed_max: float
    """Largest wheel speed (rad/s); faster set-points are scaled down, all three together."""
    v_max: float
    """Largest speed over the ground (m/s)."""
    a_max: float
    """Largest acceleration (m/s^2)."""
    command_dead_time_s: float
    """From sending a command to the wheels acting on it (what the world model predicts over)."""
    observation_delay_s: float
    """Age of a frame when it arrives (image time to arrival)."""
    watchdog_s: float
    """The bridge's motor watchdog: no valid command for this long stops the motors."""
    board: BoardConnection | None
    source: str
    """The file it was read from, for messages."""


# (table, key) -> (kind, low, high, low_open); the ranges are what a middle-size robot can be
_NUM = "number"
_SCHEMA: dict[str, dict[str, tuple]] = {
    "wheels": {
        "angles_deg": ("angles", -360.0, 360.0),
        "base_radius_m": (_NUM, 0.0, 1.0, True),
        "wheel_radius_m": (_NUM, 0.0, 0.5, True),
        "signs": ("signs",),
        "speed_max_rad_s": (_NUM, 0.0, 1000.0, True),
    },
    "limits": {
        "v_max_m_s": (_NUM, 0.0, 10.0, True),
        "a_max_m_s2": (_NUM, 0.0, 50.0, True),
    },
    "delays": {
        # the world model counts a track stale after 200 ms and predicts at most 1 s ahead
        "command_dead_time_ms": (_NUM, 0.0, 500.0, False),
        "observation_delay_ms": (_NUM, 0.0, 160.0, False),
    },
    "watchdog": {
        # the protocol's bound: a controller may rely on the motors stopping within 100 ms
        "timeout_ms": (_NUM, 10.0, 100.0, False),
    },
    "board": {
        "port": ("string",),
        "baud": ("baud", 1200, 4_000_000),
        "reply_timeout_ms": (_NUM, 1.0, 1000.0, False),
        "stop_after_ms": (_NUM, 0.0, 1000.0, True),
        "hello_timeout_ms": (_NUM, 10.0, 10_000.0, False),
    },
}
_REQUIRED = {
    "wheels": ("angles_deg", "base_radius_m", "wheel_radius_m"),
    "board": ("port",),
}
_DEFAULTS: dict[str, Any] = {
    "wheels.signs": [1, 1, 1],
    "wheels.speed_max_rad_s": 80.0,
    "limits.v_max_m_s": 2.5,
    "limits.a_max_m_s2": 4.0,
    "delays.command_dead_time_ms": 0.0,
    "delays.observation_delay_ms": 0.0,
    "watchdog.timeout_ms": 100.0,
    "board.baud": 115200,
    "board.reply_timeout_ms": 20.0,
    "board.stop_after_ms": 150.0,
    "board.hello_timeout_ms": 500.0,
}


def load_robot(path: str | Path) -> RobotDescription:
    """Read and check a robot file."""
    p = Path(path).expanduser()
    try:
        with open(p, "rb") as f:
            data = f.read(MAX_ROBOT_BYTES + 1)
    except OSError as e:
        raise RobotFileError(f"{p}: cannot read the robot file: {e.strerror or e}") from None
    if len(data) > MAX_ROBOT_BYTES:
        raise RobotFileError(f"{p}: the robot file is larger than {MAX_ROBOT_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise RobotFileError(f"{p}: the robot file is not UTF-8 text: {e}") from None
    return loads_robot(text, source=str(p))


def loads_robot(text: str, source: str = "<string>") -> RobotDescription:
    """Parse and check a robot description given as TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise RobotFileError(f"{source}: not valid TOML: {e}") from None
    except RecursionError:
        raise RobotFileError(f"{source}: not usable TOML: nested too deep") from None

    def err(field: str, msg: str) -> RobotFileError:
        return RobotFileError(f"{source}: {field}: {msg}")

    name = data.pop("name", "robot")
    if not isinstance(name, str) or not name or len(name) > 64:
        raise err("name", f"a non-empty string of at most 64 characters, got {name!r}")
    for table, t in data.items():
        if table not in _SCHEMA:
            what = "table" if isinstance(t, dict) else "key"
            raise err(table, f"unknown {what}; a robot file has name and the tables "
                             f"{', '.join(_SCHEMA)}")  # fmt: skip
    if "wheels" not in data:
        raise err("wheels", "missing: the [wheels] table with angles_deg, base_radius_m, "
                            "wheel_radius_m")  # fmt: skip
    v: dict[str, Any] = {}
    for table, keys in _SCHEMA.items():
        t = data.get(table)
        if t is None:
            continue
        if not isinstance(t, dict):
            raise err(table, f"must be a table, got {_toml_type(t)}")
        for k in t:
            if k not in keys:
                raise err(f"{table}.{k}", f"unknown key; [{table}] takes {', '.join(keys)}")
        for k in _REQUIRED.get(table, ()):
            if k not in t:
                raise err(f"{table}.{k}", "missing")
        for k, spec in keys.items():
            f = f"{table}.{k}"
            if k in t:
                v[f] = _check(spec, t[k], lambda m, f=f: err(f, m))
    for f, d in _DEFAULTS.items():
        v.setdefault(f, d)

    base, wheel = v["wheels.base_radius_m"], v["wheels.wheel_radius_m"]
    if wheel >= base:
        raise err("wheels.wheel_radius_m", f"must be smaller than base_radius_m ({base:g} m), "
                                           f"got {wheel:g}")  # fmt: skip
    try:
        kin = ThreeWheelKinematics(
            tuple(math.radians(a) for a in v["wheels.angles_deg"]),  # type: ignore[arg-type]
            base,
            wheel,
            tuple(float(s) for s in v["wheels.signs"]),  # type: ignore[arg-type]
        )
    except ValueError as e:
        raise err("wheels.angles_deg", f"{e} (angles {v['wheels.angles_deg']})") from None
    watchdog_s = v["watchdog.timeout_ms"] / 1000
    board = None
    if "board" in data:
        stop_after = v["board.stop_after_ms"] / 1000
        if stop_after <= watchdog_s:
            raise err(
                "board.stop_after_ms",
                f"must be longer than watchdog.timeout_ms ({watchdog_s * 1000:g} ms), so that "
                f"the board acts only when the bridge could not; got {stop_after * 1000:g}",
            )
        board = BoardConnection(
            v["board.port"],
            v["board.baud"],
            v["board.reply_timeout_ms"] / 1000,
            stop_after,
            v["board.hello_timeout_ms"] / 1000,
        )
    return RobotDescription(
        name=name,
        kinematics=kin,
        wheel_speed_max=v["wheels.speed_max_rad_s"],
        v_max=v["limits.v_max_m_s"],
        a_max=v["limits.a_max_m_s2"],
        command_dead_time_s=v["delays.command_dead_time_ms"] / 1000,
        observation_delay_s=v["delays.observation_delay_ms"] / 1000,
        watchdog_s=watchdog_s,
        board=board,
        source=source,
    )


def _is_number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _check(spec: tuple, x: object, err) -> Any:
    kind = spec[0]
    if kind == _NUM:
        lo, hi, lo_open = spec[1], spec[2], spec[3]
        if not _is_number(x):
            raise err(f"must be a number, got {x!r} ({_toml_type(x)})")
        x = float(x)  # type: ignore[arg-type]
        if not math.isfinite(x) or x > hi or x < lo or (lo_open and x == lo):
            lo_s = f"above {lo:g}" if lo_open else f"at least {lo:g}"
            raise err(f"must be {lo_s} and at most {hi:g}, got {x:g}")
        return x
    if kind == "angles":
        if not (isinstance(x, list) and len(x) == 3 and all(_is_number(a) for a in x)):
            raise err(f"must be three numbers (degrees, one per wheel), got {x!r}")
        for a in x:  # type: ignore[union-attr]
            if not (math.isfinite(a) and spec[1] <= a <= spec[2]):
                raise err(f"each angle must be from {spec[1]:g} to {spec[2]:g} degrees, got {a!r}")
        return [float(a) for a in x]  # type: ignore[union-attr]
    if kind == "signs":
        if not (isinstance(x, list) and len(x) == 3 and all(s in (1, -1) and not isinstance(s, bool)
                                                            for s in x)):  # fmt: skip
            raise err(f"must be three of 1 or -1 (one per wheel), got {x!r}")
        return x
    if kind == "string":
        if not isinstance(x, str) or not x:
            raise err(f"must be a non-empty string, got {x!r}")
        return x
    if kind == "baud":
        if not (isinstance(x, int) and not isinstance(x, bool)):
            raise err(f"must be an integer, got {x!r} ({_toml_type(x)})")
        if not spec[1] <= x <= spec[2]:
            raise err(f"must be from {spec[1]} to {spec[2]:,}, got {x}")
        return x
    raise AssertionError(kind)


def _toml_type(v: object) -> str:
    for t, n in ((bool, "boolean"), (int, "integer"), (float, "float"), (str, "string"),
                 (list, "array"), (dict, "table")):  # fmt: skip
        if isinstance(v, t):
            return n
    return type(v).__name__


def hardware_backend(
    robot: RobotDescription, board: Any, localisation: Any, cls: type | None = None
) -> Any:
    """A :class:`~drivers.robot.hardware.HardwareBackend` (or ``cls``, a subclass) with this
    robot's kinematics, limits and board timeout, on ``board`` and ``localisation`` (the
    team's, or the fakes)."""
    from drivers.robot.hardware import BOARD_TIMEOUT_S, HardwareBackend

    return (cls or HardwareBackend)(
        board,
        localisation,
        robot.kinematics,
        name=robot.name,
        a_max=robot.a_max,
        v_max=robot.v_max,
        wheel_speed_max=robot.wheel_speed_max,
        board_timeout=robot.board.stop_after_s if robot.board is not None else BOARD_TIMEOUT_S,
    )
