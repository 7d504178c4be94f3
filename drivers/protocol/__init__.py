"""The wire protocol between the controller and a robot-side peer (``docs/protocol.md``).

Every message is one ZeroMQ frame holding one msgpack map with a ``type`` and a protocol
version ``v``. This package is the single place that knows the layout, and its names are used
as one namespace (``from drivers import protocol as P``):

- :mod:`~drivers.protocol.messages`: the limits, the decoded messages, :class:`BadMessage`,
  the version handshake;
- :mod:`~drivers.protocol.encode`: a message to its wire map and bytes (:func:`encode` refuses
  what the other side would drop);
- :mod:`~drivers.protocol.decode`: bytes to a message (:func:`decode` raises
  :class:`BadMessage` for anything that is not exactly a valid message, and nothing else);
- :mod:`~drivers.protocol.fields`: the typed, range-checked field access decoding uses;
- :mod:`~drivers.protocol.drops`: :class:`DropCounter`, how both sides count what they drop.
"""

from drivers.protocol.decode import decode, from_wire, unpack
from drivers.protocol.drops import DropCounter
from drivers.protocol.encode import encode, pack, to_wire
from drivers.protocol.messages import (
    ACC_MAX_WIRE,
    CASE_COUNT_MAX,
    CONTROLLER_ACCEPTS,
    ERROR_CODES,
    HEADING_MAX,
    HEARTBEAT_S,
    KINDS,
    LINK_TIMEOUT_S,
    MAX_LIST,
    MAX_MESSAGE_BYTES,
    MAX_NAME,
    MAX_STR,
    MODES,
    OMEGA_MAX_WIRE,
    OUTCOMES,
    POS_MAX,
    PROTOCOL_VERSION,
    ROBOT_ACCEPTS,
    SEQ_MAX,
    STATUS_REASONS,
    SUPPORTED_VERSIONS,
    T_MAX,
    TRANSPORT_MAX_BYTES,
    TYPE_NAMES,
    VEL_MAX,
    WATCHDOG_S,
    BadMessage,
    Bye,
    CaseRef,
    Command,
    EpisodeInfo,
    Error,
    Frame,
    Hello,
    InitialState,
    Message,
    Ping,
    Pong,
    Reset,
    SimInfo,
    Status,
    Truth,
    Welcome,
    pick_version,
)

__all__ = [
    "ACC_MAX_WIRE",
    "CASE_COUNT_MAX",
    "CONTROLLER_ACCEPTS",
    "ERROR_CODES",
    "HEADING_MAX",
    "HEARTBEAT_S",
    "KINDS",
    "LINK_TIMEOUT_S",
    "MAX_LIST",
    "MAX_MESSAGE_BYTES",
    "MAX_NAME",
    "MAX_STR",
    "MODES",
    "OMEGA_MAX_WIRE",
    "OUTCOMES",
    "POS_MAX",
    "PROTOCOL_VERSION",
    "ROBOT_ACCEPTS",
    "SEQ_MAX",
    "STATUS_REASONS",
    "SUPPORTED_VERSIONS",
    "TRANSPORT_MAX_BYTES",
    "TYPE_NAMES",
    "T_MAX",
    "VEL_MAX",
    "WATCHDOG_S",
    "BadMessage",
    "Bye",
    "CaseRef",
    "Command",
    "DropCounter",
    "EpisodeInfo",
    "Error",
    "Frame",
    "Hello",
    "InitialState",
    "Message",
    "Ping",
    "Pong",
    "Reset",
    "SimInfo",
    "Status",
    "Truth",
    "Welcome",
    "decode",
    "encode",
    "from_wire",
    "pack",
    "pick_version",
    "to_wire",
    "unpack",
]
