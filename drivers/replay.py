"""Replaying a link log through a controller step, and reporting every command that differs.

The frames the controller saw (records ``frame``, in order) go through a fresh controller
step; each replayed command is compared with the command recorded in answer to the same frame
(the ``cmd`` record whose ``frame_seq`` is that frame's ``seq``). Commands sent while the link
was stale (``frame_seq`` -1, a brake) answer no frame: they are counted, not compared, because
the behaviours do not run then. A frame no command answered is reported as a difference, except
the log's last frame (the log may end between a frame and its command), a frame followed
by a ``reset`` or ``welcome`` before any command (the controller ended the episode instead),
and a frame followed by a stale brake (the link went stale before the loop acted on it: the
first frame, received while the run was still setting up, can be one).

After a ``reset`` the controller waits for its new episode: frames still of an older one
(sim-only ``episode.reset_seq`` not the reset's ``seq``) are neither fed to the step nor
compared. A step with a ``reset()`` method is reset at the new episode's first frame, as the
control loop resets its controller there.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from drivers import protocol as P
from drivers.record import read_log
from tribots.core.types import DriveCommand, SensorFrame

Step = Callable[[SensorFrame], DriveCommand]


@dataclass(frozen=True)
class Difference:
    frame_seq: int
    recorded: DriveCommand | None
    replayed: DriveCommand
    delta: float
    """Largest absolute difference of ax, ay, face (inf if brake flags or face presence differ,
    or nothing was recorded)."""

    def as_dict(self) -> dict[str, Any]:
        def c(x: DriveCommand | None) -> dict | None:
            if x is None:
                return None
            return {"ax": x.ax, "ay": x.ay, "brake": x.brake, "face": x.face}

        return {
            "frame_seq": self.frame_seq,
            "recorded": c(self.recorded),
            "replayed": c(self.replayed),
            "delta": self.delta,
        }


@dataclass
class ReplayReport:
    frames: int = 0
    compared: int = 0
    stale_commands: int = 0
    skipped: int = 0
    """Frames of an old episode after a reset (not fed, not compared)."""
    differences: list[Difference] = field(default_factory=list)
    torn_bytes: int = 0
    problem: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "compared": self.compared,
            "differ": len(self.differences),
            "stale_commands": self.stale_commands,
            "skipped_frames": self.skipped,
            "torn_bytes": self.torn_bytes,
            "problem": self.problem,
            "meta": self.meta,
            "differences": [d.as_dict() for d in self.differences],
        }


def command_delta(a: DriveCommand, b: DriveCommand) -> float:
    """0 if equal; the largest component difference; inf if they differ in kind."""
    if a.brake != b.brake:
        return math.inf
    if a.brake:
        return 0.0  # a brake ignores ax, ay
    if (a.face is None) != (b.face is None):
        return math.inf
    d = max(abs(a.ax - b.ax), abs(a.ay - b.ay))
    if a.face is not None and b.face is not None:
        d = max(d, abs(a.face[0] - b.face[0]), abs(a.face[1] - b.face[1]))
    return d


def _frame(m: dict[str, Any]) -> SensorFrame:
    msg = P.from_wire(m, version=m.get("v", P.PROTOCOL_VERSION))
    if not isinstance(msg, P.Frame):
        raise P.BadMessage("type", "frame record holds no frame")
    return msg.sensor


def _command(m: dict[str, Any]) -> P.Command:
    msg = P.from_wire(m, version=m.get("v", P.PROTOCOL_VERSION))
    if not isinstance(msg, P.Command):
        raise P.BadMessage("type", "cmd record holds no command")
    return msg


def replay(
    path: str,
    step: Step,
    tol: float = 0.0,
    observe: Callable[[int, DriveCommand], None] | None = None,
) -> ReplayReport:
    """Re-run ``step`` over the frames of the log at ``path``; compare with what was sent.
    ``observe(i, command)`` after each step: ``i`` is the frame's place in the log's records
    (the live view's replay shows each step beside its record)."""
    log = read_log(path)
    rep = ReplayReport(torn_bytes=log.torn_bytes, problem=log.problem, meta=log.header.get("meta"))
    pending: tuple[int, DriveCommand] | None = None  # (frame seq, replayed command)
    awaiting: int | None = None  # seq of a reset whose episode has not started yet
    bad = 0
    for i, rec in enumerate(log.records):
        kind, m = rec.get("k"), rec.get("m")
        if not isinstance(m, dict):
            continue
        try:
            if kind == "frame":
                sensor = _frame(m)
                if awaiting is not None:
                    ep = m.get("episode")
                    if isinstance(ep, dict) and ep.get("reset_seq") != awaiting:
                        rep.skipped += 1
                        continue  # still the old episode: the controller waits
                    awaiting = None
                    if isinstance(ep, dict) and callable(getattr(step, "reset", None)):
                        step.reset()  # type: ignore[attr-defined]
                if pending is not None:
                    rep.differences.append(Difference(pending[0], None, pending[1], math.inf))
                rep.frames += 1
                pending = (sensor.seq, step(sensor))
                if observe is not None:
                    observe(i, pending[1])
            elif kind == "cmd":
                c = _command(m)
                if c.frame_seq < 0:
                    rep.stale_commands += 1
                    pending = None  # the loop braked instead of acting on that frame
                elif pending is not None and c.frame_seq == pending[0]:
                    rep.compared += 1
                    d = command_delta(c.cmd, pending[1])
                    if d > tol:
                        rep.differences.append(Difference(pending[0], c.cmd, pending[1], d))
                    pending = None
            elif kind in ("welcome", "reset"):
                # a new session (frame numbers start again), or the controller ended the
                # episode instead of answering the frame: nothing to compare
                pending = None
                if kind == "reset" and isinstance(m.get("seq"), int):
                    awaiting = m["seq"]
        except P.BadMessage:
            bad += 1
    if bad:
        rep.problem = (rep.problem + "; " if rep.problem else "") + f"{bad} unreadable records"
    return rep
