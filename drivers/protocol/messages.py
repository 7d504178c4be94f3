"""The messages of the link: their limits, their fields, and the error a bad one raises.

The dataclasses are the decoded messages; :data:`TYPE_NAMES` gives each its ``type`` on the
wire. The numbers here are the protocol's own (``docs/protocol.md``); the control cycle is
:data:`tribots.core.constants.CYCLE_DT`.
"""

import math
from dataclasses import dataclass

from tribots.core.constants import (
    ACC_MAX_WIRE,  # noqa: F401 - one of the limits below, kept in tribots.core for behaviours
    CYCLE_DT,
)
from tribots.core.types import DriveCommand, SensorFrame

PROTOCOL_VERSION = 1
"""The version this module speaks."""
SUPPORTED_VERSIONS = (1,)
"""Versions this side can speak; the handshake picks the highest one both sides have."""

MAX_MESSAGE_BYTES = 4096
"""Largest valid message; a longer one is dropped without being decoded."""
TRANSPORT_MAX_BYTES = 65536
"""``ZMQ_MAXMSGSIZE`` on every socket: a peer sending more is disconnected by libzmq."""
MAX_STR = 256
MAX_NAME = 64
MAX_LIST = 16

WATCHDOG_S = 0.1
"""The motors stop when no valid command has arrived for this long (s)."""
HEARTBEAT_S = 0.05
"""Each side sends something at least this often (a ping when it has nothing else)."""
LINK_TIMEOUT_S = 0.1
"""A peer that has sent nothing valid for this long is silent: the link is stale."""

# Ranges of the numbers on the wire (SI units).
SEQ_MAX = 2**63 - 1
T_MAX = 1e10
"""Clock readings (s) are in [0, T_MAX]."""
POS_MAX = 100.0
"""Positions (m) are within +-POS_MAX of the field centre."""
HEADING_MAX = 2.0 * math.pi
VEL_MAX = 20.0
"""Velocities (m/s) per axis."""
OMEGA_MAX_WIRE = 50.0
"""Heading rates (rad/s)."""
CASE_COUNT_MAX = 50_000
"""Largest test set a reset may name: the standard set. A simulator draws the whole set to
take one case; 50,000 take ~50-80 ms here, inside the watchdog's 100 ms (10^6 took 1.5 s, a
stalled link)."""
RESET_POS_MAX = 50.0
"""Positions (m, per axis) a reset may place robot or ball at: half the wire's ``POS_MAX``."""
RESET_SPEED_MAX = 5.0
"""Speeds (m/s) a reset may give robot or ball. With the positions above nothing leaves the
wire's range within an episode (the ball rolls at most 5²/(2·0.5) = 25 m; the robot moves at
its ``v_max``), so a reset cannot silence the link."""

OUTCOMES = ("running", "intercept", "contact", "timeout")
KINDS = ("sim", "robot")
MODES = ("realtime", "lockstep")
STATUS_REASONS = ("startup", "watchdog", "command", "bye", "replaced")
ERROR_CODES = ("version", "hello_required", "unsupported", "replaced", "bad_reset")

CONTROLLER_ACCEPTS = frozenset({"welcome", "frame", "status", "ping", "pong", "error"})
"""Message types a controller takes from the robot side."""
ROBOT_ACCEPTS = frozenset({"hello", "cmd", "ping", "pong", "reset", "bye"})
"""Message types a robot side takes from the controller."""


class BadMessage(Exception):
    """A message that is dropped: ``reason`` is a short code, ``detail`` says what was wrong.

    Reasons: ``size``, ``decode``, ``structure``, ``version``, ``type``, ``field``, ``range``,
    ``unexpected`` (valid, but not allowed from this peer or now), ``multipart``, ``peer``
    (from a peer that has not said hello), ``order`` (a frame older than the last one).
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# ----------------------------------------------------------------------------- messages


@dataclass(frozen=True, slots=True)
class Hello:
    """Controller -> robot: open (or re-open) a session."""

    versions: tuple[int, ...] = SUPPORTED_VERSIONS
    name: str = "tribots"
    truth: bool = False
    """Ask a simulator to include the true state in frames (sim-only, for evaluation)."""


@dataclass(frozen=True, slots=True)
class SimInfo:
    """What a simulator tells about itself in its welcome (sim-only)."""

    preset: str
    v_max: float
    command_delay_cycles: int
    observation_delay_cycles: int
    noisy: bool
    max_time: float


@dataclass(frozen=True, slots=True)
class Welcome:
    """Robot -> controller: the session is open; the robot side's parameters."""

    version: int
    name: str
    kind: str
    mode: str
    cycle_s: float = CYCLE_DT
    watchdog_s: float = WATCHDOG_S
    heartbeat_s: float = HEARTBEAT_S
    max_bytes: int = MAX_MESSAGE_BYTES
    a_max: float = 4.0
    capabilities: tuple[str, ...] = ()
    sim: SimInfo | None = None


@dataclass(frozen=True, slots=True)
class EpisodeInfo:
    """Where a simulated episode stands (sim-only)."""

    id: int
    cycle: int
    outcome: str
    time: float
    reset_seq: int = -1
    """Seq of the reset message that started this episode, -1 if none did."""


@dataclass(frozen=True, slots=True)
class Truth:
    """The true state now, for evaluation only (sim-only; a controller must not use it)."""

    t: float
    robot: tuple[float, float, float, float, float, float]
    """x, y (m), heading (rad), vx, vy (m/s), omega (rad/s)."""
    ball: tuple[float, float, float, float]
    """x, y (m), vx, vy (m/s)."""


@dataclass(frozen=True, slots=True)
class Frame:
    """Robot -> controller: one cycle's sensor readings."""

    sensor: SensorFrame
    cmd_seq: int = -1
    """Seq of the last valid command the robot side took, -1 if none yet."""
    episode: EpisodeInfo | None = None
    truth: Truth | None = None


@dataclass(frozen=True, slots=True)
class Command:
    """Controller -> robot: the drive command for the coming cycle."""

    seq: int
    cmd: DriveCommand
    frame_seq: int = -1
    """Seq of the frame this command answers, -1 if none (e.g. a stop while stale)."""
    t: float = 0.0
    """Controller clock when sent (s)."""


@dataclass(frozen=True, slots=True)
class Status:
    """Robot -> controller: the motors stopped or started again."""

    t: float
    motors_stopped: bool
    reason: str
    cmd_seq: int = -1


@dataclass(frozen=True, slots=True)
class Ping:
    seq: int
    t: float = 0.0


@dataclass(frozen=True, slots=True)
class Pong:
    seq: int
    t: float = 0.0
    dropped: int = 0
    """How many bad messages the answering side has dropped so far."""


@dataclass(frozen=True, slots=True)
class InitialState:
    robot: tuple[float, float, float, float, float, float]
    """x, y, heading, vx, vy, omega."""
    ball: tuple[float, float, float, float]
    """x, y, vx, vy."""


@dataclass(frozen=True, slots=True)
class CaseRef:
    """Test case ``index`` of ``make_cases(preset, count, seed)`` on the simulator."""

    seed: int
    count: int
    index: int


@dataclass(frozen=True, slots=True)
class Reset:
    """Controller -> simulator: start a new episode (sim-only capability ``reset``)."""

    seq: int
    state: InitialState | None = None
    case: CaseRef | None = None


@dataclass(frozen=True, slots=True)
class Error:
    """Either way, answering a message that cannot be served."""

    code: str
    message: str = ""
    versions: tuple[int, ...] = SUPPORTED_VERSIONS
    ref_seq: int = -1


@dataclass(frozen=True, slots=True)
class Bye:
    """Controller -> robot: the controller leaves; the motors stop now."""


# ----------------------------------------------------------------------------- all of them

Message = Hello | Welcome | Frame | Command | Status | Ping | Pong | Reset | Error | Bye

TYPE_NAMES: dict[type, str] = {
    Hello: "hello",
    Welcome: "welcome",
    Frame: "frame",
    Command: "cmd",
    Status: "status",
    Ping: "ping",
    Pong: "pong",
    Reset: "reset",
    Error: "error",
    Bye: "bye",
}


def pick_version(offered: tuple[int, ...]) -> int | None:
    """The highest version in both ``offered`` and :data:`SUPPORTED_VERSIONS`, or None."""
    common = set(offered) & set(SUPPORTED_VERSIONS)
    return max(common) if common else None
