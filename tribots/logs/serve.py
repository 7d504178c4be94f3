"""``tribots replay LOG --serve ENDPOINT``: play the robot side of a log into a live controller,
as ``ros2 bag play`` does.

A :class:`LogBridge` is the ordinary robot-side bridge (:mod:`drivers.robot.bridge`: binding,
hello and welcome, validation, watchdog, heartbeats) on a :class:`LogBackend` that reads the
logged frames instead of sensors. It answers a controller's hello with the log's welcome (its
name, kind, limits, simulator info; its capabilities but ``reset``: a log cannot start an
episode on request) and sends the frames the logged controller saw, in order:

* lockstep (default): one frame per command received, as fast as the controller answers;
* ``--realtime``: each frame when its logged time has come (the log's pace, gaps included,
  to the bridge's cycle of 40 ms), whatever the controller does.

The commands the live controller sends are counted (and otherwise only fed to the watchdog).
When the log has no frame left the bridge stops; the controller then sees the link go
quiet, as after a robot switched off.
"""

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from drivers import protocol as P
from drivers.record import Log, LogError
from drivers.robot.backends import Reading, ResetUnsupported
from drivers.robot.bridge import Bridge
from tribots.core.types import DriveCommand

__all__ = ["LogBackend", "LogBridge", "ServeReport", "log_bridge", "serve"]


class LogBackend:
    """The robot side of a log: its frames, one per :meth:`read`; commands are counted."""

    def __init__(self, log: Log, realtime: bool = False) -> None:
        welcome = next((r for r in log.records if r.get("k") == "welcome"), None)
        if welcome is None:
            raise LogError("the log holds no welcome (nothing to answer a hello with)")
        try:
            w = P.from_wire(welcome["m"], version=welcome["m"].get("v", P.PROTOCOL_VERSION))
        except (P.BadMessage, AttributeError, TypeError):
            w = None
        if not isinstance(w, P.Welcome):
            raise LogError("the log's welcome record holds no welcome")
        self.welcome = w
        self.name = w.name
        self.kind = w.kind
        self.a_max = w.a_max
        self.capabilities = tuple(c for c in w.capabilities if c != "reset")
        self.sim_info = w.sim
        self.frames: list[tuple[float, P.Frame]] = []
        self.bad = 0
        for r in log.records:
            if r.get("k") != "frame" or not isinstance(r.get("m"), dict):
                continue
            try:
                f = P.from_wire(r["m"], version=r["m"].get("v", P.PROTOCOL_VERSION))
            except P.BadMessage:
                self.bad += 1
                continue
            if isinstance(f, P.Frame):
                t = r.get("t")
                self.frames.append((float(t) if isinstance(t, int | float) else math.nan, f))
        if not self.frames:
            raise LogError("the log holds no frames")
        self.realtime = realtime
        self.next = 0
        """Index of the next frame to send."""
        self.commands = 0
        self.stops = 0
        self._start: float | None = None
        self.done = threading.Event()
        """Set once every frame was sent (lockstep: and the last one answered)."""

    def due(self) -> bool:
        """Whether a frame is to be sent now (realtime: its logged time has come)."""
        if self.next >= len(self.frames):
            return False
        if not self.realtime:
            return True
        now = time.monotonic()
        if self._start is None:
            self._start = now
        t0 = self.frames[0][0]
        t = self.frames[self.next][0]
        return not math.isfinite(t - t0) or now - self._start >= t - t0

    def step(self, cmd: DriveCommand | None) -> None:
        if self.next >= len(self.frames) and not self.realtime:
            self.done.set()  # the last frame was answered

    def stop(self) -> None:
        self.stops += 1

    def read(self, truth: bool = False) -> Reading:
        f = self.frames[self.next][1]
        self.next += 1
        if self.realtime and self.next >= len(self.frames):
            self.done.set()
        s = f.sensor
        return Reading(s.t, s.robot_pose, s.odometry, s.ball, f.episode, f.truth if truth else None)

    def reset(self, msg: P.Reset) -> None:
        raise ResetUnsupported("a log being played cannot start episodes")

    def close(self) -> None:
        pass


class LogBridge(Bridge):
    """A bridge that sends a frame only when its :class:`LogBackend` has one due, and counts
    the commands it is sent."""

    backend: LogBackend

    def _send_frame(self) -> None:
        if self.backend.due():
            super()._send_frame()

    def _on_command(self, msg: P.Command, now: float) -> None:
        self.backend.commands += 1
        super()._on_command(msg, now)


@dataclass
class ServeReport:
    endpoint: str
    mode: str
    frames_in_log: int
    frames_sent: int
    commands_received: int
    commands_in_log: int
    hellos: int
    finished: bool
    """Every frame was sent (and, lockstep, answered)."""
    counts: dict[str, Any] = field(default_factory=dict)


def log_bridge(
    log: Log, endpoint: str, realtime: bool = False, allow_remote: bool = False
) -> LogBridge:
    """A bridge that plays ``log`` at ``endpoint`` (not bound yet: ``open`` or ``run``)."""
    backend = LogBackend(log, realtime)
    w = backend.welcome
    return LogBridge(
        backend,
        endpoint,
        mode="realtime" if realtime else "lockstep",
        allow_remote=allow_remote,
        name=w.name,
        cycle_s=w.cycle_s,
        watchdog_s=w.watchdog_s,
        heartbeat_s=w.heartbeat_s,
    )


def serve(
    bridge: LogBridge,
    log: Log,
    stop: threading.Event | None = None,
    max_seconds: float | None = None,
    linger_s: float = 0.2,
    on_ready: Any = None,
) -> ServeReport:
    """Run ``bridge`` until the log is played (then ``linger_s`` more, for the last command
    in flight), ``stop`` is set, or ``max_seconds`` pass."""
    stop = stop or threading.Event()
    b = bridge.backend

    def watch() -> None:
        while not stop.is_set():
            if b.done.wait(0.05):
                stop.wait(linger_s)
                stop.set()

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    try:
        bridge.run(stop=stop, max_seconds=max_seconds, on_ready=on_ready)
    except KeyboardInterrupt:
        pass  # stopped by the user: the report says how far it got
    finally:
        stop.set()
        th.join(5)
        bound = bridge.bound or bridge.endpoint
        bridge.close()
    return ServeReport(
        endpoint=str(bound),
        mode=bridge.mode,
        frames_in_log=len(b.frames),
        frames_sent=bridge.counts["frame"],
        commands_received=b.commands,
        commands_in_log=sum(1 for r in log.records if r.get("k") == "cmd"),
        hellos=bridge.counts["hello"],
        finished=b.done.is_set(),
        counts=dict(bridge.counts),
    )
