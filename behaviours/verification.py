"""Command verification: each candidate command is checked before an arbitrator uses it.

A verifier is a callable ``(command, world) -> str | None``: None when the command may be
sent, else why not (the reason goes into the trace). An arbitrator that gets a rejected
command from an option tries the next option in the same tick (the peer's
``getAndVerifyCommand``, KIT-MRT/arbitration_graphs). The default, :func:`within_limits`,
passes a ``DriveCommand`` whose numbers are finite and which a robot takes: each axis of the
acceleration within :data:`ACC_LIMIT`, what the link carries
(``tribots.core.constants.ACC_MAX_WIRE``; the robot side refuses more, and the driver would
brake instead). A larger magnitude than the drive's ``a_max`` is not an error: the drive
clips it, and the built-in behaviours command the reference 4 m/s^2 on a gentler robot too.
:func:`within_a_max` is the strict one (at most ``A_MAX``), for a tree that wants it.

A tree names another in TOML (``[tree] verifier = "module:callable"``, or on any arbitrator's
table); an arbitrator without one uses its parent's.
"""

import math
from collections.abc import Callable

from behaviours.base import command_problem
from tribots.core.callables import ExternalPolicyError, load_callable
from tribots.core.constants import A_MAX, ACC_MAX_WIRE
from tribots.core.types import WorldState

__all__ = [
    "ACC_LIMIT",
    "A_TOLERANCE",
    "DEFAULT_VERIFIER",
    "Verifier",
    "accept_all",
    "load_verifier",
    "within_a_max",
    "within_limits",
]

Verifier = Callable[[object, WorldState], "str | None"]

ACC_LIMIT = ACC_MAX_WIRE
"""The most acceleration per axis (m/s^2) a command may ask for: what the link carries."""

A_TOLERANCE = 1e-6
"""Relative slack on the acceleration limit: a command of exactly ``A_MAX`` computed as
``A_MAX * (cos, sin)`` may come out a rounding error above it."""

DEFAULT_VERIFIER = "behaviours.verification:within_limits"


def within_limits(command: object, world: WorldState) -> str | None:
    """None for a finite ``DriveCommand`` a robot takes (each axis within ``ACC_LIMIT``; a
    brake always passes), else why not."""
    why = command_problem(command)
    if why is not None or command.brake:  # type: ignore[union-attr]
        return why
    ax, ay = command.ax, command.ay  # type: ignore[union-attr]
    if -ACC_LIMIT <= ax <= ACC_LIMIT and -ACC_LIMIT <= ay <= ACC_LIMIT:
        return None
    axis, a = ("ax", ax) if abs(ax) > ACC_LIMIT else ("ay", ay)
    return f"{axis} = {a:.6g} m/s^2 is beyond the robot's {ACC_LIMIT:g} m/s^2"


def within_a_max(command: object, world: WorldState) -> str | None:
    """None for a finite ``DriveCommand`` of at most ``A_MAX`` (a brake always passes)."""
    why = command_problem(command)
    if why is not None or command.brake:  # type: ignore[union-attr]
        return why
    a = math.hypot(command.ax, command.ay)  # type: ignore[union-attr]
    if a > A_MAX * (1.0 + A_TOLERANCE):
        return f"acceleration {a:.6g} m/s^2 is above the limit {A_MAX:g} m/s^2"
    return None


def accept_all(command: object, world: WorldState) -> str | None:
    """The peer's placebo verifier: passes everything (the tree's output is still made a stop
    if it is not a finite ``DriveCommand``)."""
    return None


def load_verifier(spec: "str | Verifier | None") -> Verifier | None:
    """A verifier from ``module:callable`` (or a callable as is; None stays None)."""
    if spec is None or callable(spec):
        return spec
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"verifier must be 'module:callable', got {spec!r}")
    try:
        return load_callable(spec)
    except ExternalPolicyError as e:
        msg = str(e)
        msg = msg.replace("policy ", "verifier ", 1) if msg.startswith("policy ") else msg
        raise ValueError(msg if msg.startswith("verifier ") else f"verifier {msg}") from None
