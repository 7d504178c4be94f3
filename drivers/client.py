"""The controller side of the link: a ZeroMQ DEALER that hands the control loop the newest frame.

:class:`Driver` has no thread of its own; the loop calls it once a cycle and it never blocks
longer than the timeout it is given:

- ``poll(timeout)`` reads everything that has arrived (validating each message, dropping and
  counting bad ones), keeps only the newest frame, and returns it, or None if no new frame
  came within ``timeout``. Older frames that arrived in the same cycle are skipped (counted
  in ``stats()["superseded"]``): the loop never works through a backlog.
- ``send(cmd, frame_seq)`` sends a drive command without blocking; an invalid command (a NaN
  from a behaviour) is replaced by a stop and logged.
- ``stale`` is True when the robot side has sent nothing valid for ``link_timeout`` (100 ms)
  or no session is open: the world model is then stale and behaviours must stop (the control
  loop, :class:`tribots.runtime.loop.ControlLoop`, then sends a brake instead of deciding).
- When the peer is silent it says hello again every ``hello_interval``; when it stays silent
  the socket is rebuilt; so a restarted robot side is picked up by itself.

With a :class:`drivers.record.Recorder` every frame received and command sent is logged.
"""

import logging
import time
from collections import Counter
from collections.abc import Callable

import zmq

from drivers import protocol as P
from drivers.link_socket import LinkPoller, LinkSocket, link_socket
from drivers.security import ClientKeys, apply_client_keys, check_connect_endpoint, configure
from tribots.core.types import DriveCommand

log = logging.getLogger(__name__)

DRAIN_BUDGET_S = 0.01
"""Longest time one poll spends reading messages before it returns what it has."""


EARLY_RECORDS_MAX = 10_000
"""Messages kept for a recorder not yet attached (about 7 minutes of frames): a run attaches
its recorder within a second or two; the rest would be counted as ``early_dropped``."""


class Driver:
    """The controller's end of the link to one robot-side peer."""

    def __init__(
        self,
        endpoint: str,
        *,
        curve: ClientKeys | None = None,
        name: str = "tribots",
        truth: bool = False,
        link_timeout: float = P.LINK_TIMEOUT_S,
        hello_interval: float = 0.1,
        heartbeat_s: float = P.HEARTBEAT_S,
        rebuild_after: float = 2.0,
        recorder=None,
        clock: Callable[[], float] = time.monotonic,
        keep_for_recorder: bool = False,
    ) -> None:
        self.clock = clock
        """The driver's time source (a test passes a fake one to check the staleness limit)."""
        self.endpoint = check_connect_endpoint(endpoint)
        self.curve = curve
        self.name = name
        self.truth = truth
        self.link_timeout = link_timeout
        self.hello_interval = hello_interval
        self.heartbeat_s = heartbeat_s
        self.rebuild_after = rebuild_after
        self.recorder = recorder
        self._early: list[tuple[str, dict]] | None = (
            [] if keep_for_recorder and recorder is None else None
        )
        """What a recorder attached later must log (``attach_recorder``), in order: a run
        learns from the welcome how to name its log, after frames may have come."""
        self.drops = P.DropCounter("controller", log)
        self.counts: Counter[str] = Counter()
        self.welcome: P.Welcome | None = None
        self.version = P.PROTOCOL_VERSION
        self.last_frame: P.Frame | None = None
        self.last_status: P.Status | None = None
        self.last_pong: P.Pong | None = None
        self.last_error: P.Error | None = None
        self.motors_stopped = True
        self.replaced = False
        self._last_seq = -1
        self._cmd_seq = 0
        self._ping_seq = 0
        self._reset_seq = 0
        self._last_rx = -1e9
        self._last_tx = -1e9
        self._last_hello = -1e9
        self._stale_since: float | None = clock()
        self._was_stale = True
        self._pending: P.Frame | None = None
        self._pending_bytes = b""
        """The bytes ``_pending`` came in: what the log keeps of it (decoded only if logged)."""
        self._lockstep = False
        """The session's robot side answers each command with one frame (its welcome says)."""
        self.ctx: zmq.Context | None = None
        self.sock: LinkSocket | None = None
        self._poller: zmq.Poller | None = None

    # ------------------------------------------------------------------ lifetime

    def open(self) -> "Driver":
        if self.ctx is None:
            self.ctx = zmq.Context()
        self._make_socket()
        self._wait_connected()
        self._say_hello(self.clock())
        return self

    def _wait_connected(self) -> None:
        """Wait (at most ``hello_interval``) for the connection to be up: with ``IMMEDIATE``
        a hello sent before it is dropped, and the next one goes ``hello_interval`` later."""
        assert self.sock is not None
        self.sock.poll(max(1, int(self.hello_interval * 1000)), zmq.POLLOUT)

    def _make_socket(self) -> None:
        assert self.ctx is not None
        sock = link_socket(self.ctx, zmq.DEALER)
        configure(sock)
        sock.setsockopt(zmq.IMMEDIATE, 1)  # queue nothing for a peer that is not there
        if self.curve is not None:
            apply_client_keys(sock, self.curve)
        sock.connect(self.endpoint)
        self.sock = sock
        self._poller = LinkPoller()
        self._poller.register(sock, zmq.POLLIN)

    def _rebuild(self) -> None:
        if self.sock is not None:
            self.sock.close(0)
        self.counts["reconnects"] += 1
        log.info("controller: rebuilding the link to %s", self.endpoint)
        self._make_socket()

    def close(self, bye: bool = True) -> None:
        self._skip_pending()  # a frame received but never handed out is still logged
        if self.sock is not None:
            if bye and self.connected:
                self._send(P.Bye())
                self.sock.close(100)  # give the bye a moment to leave
            else:
                self.sock.close(0)
            self.sock = None
        if self.ctx is not None:
            self.ctx.term()
            self.ctx = None
        if self.recorder is not None:
            self.recorder.close()

    def __enter__(self) -> "Driver":
        if self.sock is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ state

    @property
    def connected(self) -> bool:
        """A session is open (a welcome came and nothing since ended it)."""
        return self.welcome is not None

    @property
    def stale(self) -> bool:
        """No session, or nothing valid from the robot side for ``link_timeout``."""
        return self._stale_at(self.clock())

    def _stale_at(self, now: float) -> bool:
        return self.welcome is None or now - self._last_rx > self.link_timeout

    def stats(self) -> dict:
        return {
            "connected": self.connected,
            "stale": self.stale,
            "frames": self.counts["frame"],
            "superseded": self.counts["superseded"],
            "commands": self.counts["cmd"],
            "reconnects": self.counts["reconnects"],
            "stale_events": self.counts["stale"],
            "dropped": self.drops.as_dict(),
            "counts": dict(self.counts),
        }

    # ------------------------------------------------------------------ sending

    def _send(self, msg: P.Message | bytes) -> bytes | None:
        """Send ``msg`` (a message, or a command's bytes) without blocking; its bytes if it
        left, else None. ``ValueError`` if the other side would drop the message."""
        if self.sock is None:
            return None
        data = msg if type(msg) is bytes else P.encode(msg, self.version)
        try:
            self.sock.send(data, flags=zmq.NOBLOCK)
        except zmq.Again:
            self.counts["send_dropped"] += 1
            return None
        except zmq.ZMQError as e:
            self.counts["send_errors"] += 1
            log.warning("controller: send failed: %s", e)
            return None
        self._last_tx = self.clock()
        return data

    def send(self, cmd: DriveCommand, frame_seq: int = -1) -> int | None:
        """Send a drive command answering frame ``frame_seq``; its seq, or None if not sent.

        A command that is not valid on the wire (NaN, infinite, out of range) is not sent:
        a stop is sent in its place and the error logged. Nothing is sent without a session.
        """
        if not self.connected:
            self.counts["not_connected"] += 1
            return None
        self._cmd_seq += 1
        now = self.clock()
        try:
            data = self._send(P.encode_cmd(self._cmd_seq, cmd, frame_seq, now, self.version))
        except ValueError as e:
            self.counts["invalid_command"] += 1
            log.error("controller: the controller produced an invalid command (%s); braking", e)
            cmd = DriveCommand.stop()
            data = self._send(P.Command(self._cmd_seq, cmd, frame_seq, now))
        if data is None:
            return None
        self.counts["cmd"] += 1
        seq = self._cmd_seq
        self.note("cmd", lambda: P.cmd_wire(seq, cmd, frame_seq, now, self.version))
        return self._cmd_seq

    def reset(
        self, state: P.InitialState | None = None, case: P.CaseRef | None = None
    ) -> int | None:
        """Ask a simulator for a new episode; the seq to look for in ``episode.reset_seq``."""
        if not self.connected:
            return None
        self._reset_seq += 1
        msg = P.Reset(self._reset_seq, state, case)
        if self._send(msg) is None:
            return None
        self.note("reset", lambda: P.to_wire(msg, self.version))
        return self._reset_seq

    def ping(self) -> int | None:
        self._ping_seq += 1
        return self._ping_seq if self._send(P.Ping(self._ping_seq, self.clock())) else None

    def _say_hello(self, now: float) -> None:
        self._last_hello = now
        self._send(P.Hello(P.SUPPORTED_VERSIONS, self.name, self.truth))
        self.counts["hello"] += 1

    # ------------------------------------------------------------------ receiving

    def poll(self, timeout: float = 0.0) -> P.Frame | None:
        """The newest frame not handed out before, waiting at most ``timeout`` seconds."""
        now = self.clock()
        deadline = now + max(0.0, timeout)
        first: list[bytes] | None = None  # a message the wait received
        waited = False
        if timeout > 0.0 and self._pending is None and self.sock is not None:
            # Waiting anyway: the blocking receive says whether a message waits, as a zero
            # poll first would (in lockstep it never does: the frame is still on its way), for
            # no longer than until the service is due.
            wait = min(timeout, self._service_due(now) - now)
            if wait > 0.0:
                first, waited = self._receive_within(wait), True
        while True:
            if first is not None or not waited:
                self._drain(first)
            now = self.clock()
            self._service(now)
            if self._pending is not None:
                f, self._pending = self._pending, None
                self._last_seq = f.sensor.seq
                self.last_frame = f
                self.counts["frame"] += 1
                self._record_received("frame", self._pending_bytes)
                return f
            left = deadline - now
            if left <= 0 or self.sock is None:
                return None
            wait = min(left, self.hello_interval, self.heartbeat_s)
            first, waited = self._receive_within(wait), True  # blocks until one comes

    def wait_frame(
        self, timeout: float, pred: Callable[[P.Frame], bool] | None = None
    ) -> P.Frame | None:
        """Poll until a frame satisfying ``pred`` (any frame if None) or ``timeout`` passes."""
        deadline = self.clock() + timeout
        while True:
            f = self.poll(max(0.0, deadline - self.clock()))
            if f is not None and (pred is None or pred(f)):
                return f
            if self.clock() >= deadline:
                return None

    def _receive_within(self, wait: float) -> list[bytes] | None:
        """A message, waiting for it at most ``wait`` seconds (whole milliseconds, at least
        one); None if none came (:meth:`~drivers.link_socket.LinkSocket.recv_within`)."""
        assert self.sock is not None
        try:
            return self.sock.recv_within(max(1, int(wait * 1000)))
        except zmq.ZMQError as e:
            log.warning("controller: receive failed: %s", e)
            return None

    def _drain(self, first: list[bytes] | None = None) -> None:
        """Handle ``first`` (a message just received) and what else has arrived, for at most
        ``DRAIN_BUDGET_S``. The poller is asked, not the socket, whether another message
        waits: a refused receive (``zmq.Again``) costs twice a poll here, on every cycle. In
        lockstep it is not asked after a frame: one frame answers each command, and anything
        behind it (a ping) is read by the next poll."""
        if self.sock is None:
            return
        poller = self._poller
        if first is None and poller is not None and not poller.poll(0):
            return
        t_end = self.clock() + DRAIN_BUDGET_S
        parts = first
        while self.clock() < t_end:
            if parts is None:
                try:
                    parts = self.sock.recv_multipart(flags=zmq.NOBLOCK)
                except zmq.Again:
                    return
                except zmq.ZMQError as e:
                    log.warning("controller: receive failed: %s", e)
                    return
            if len(parts) != 1:
                self.drops.drop(P.BadMessage("multipart", f"{len(parts)} parts, a message is one"))
                parts = None
                continue
            data, parts = parts[0], None
            try:
                self._handle(data)
            except P.BadMessage as e:
                self.drops.drop(e, f"robot side {self.endpoint}")
            if self._lockstep and self._pending is not None:
                return
            if poller is not None and not poller.poll(0):
                return

    def _handle(self, data: bytes) -> None:
        msg = P.decode(data, accept=P.CONTROLLER_ACCEPTS, version=self.version)
        now = self.clock()
        if type(msg) is P.Frame and self.welcome is not None:  # the message of every cycle
            self._on_frame(msg, data, now)
            return
        d = P.unpack(data)  # what the log keeps of the other messages: the map received
        if isinstance(msg, P.Welcome):
            if msg.version not in P.SUPPORTED_VERSIONS:
                raise P.BadMessage("version", f"welcome picks version {msg.version}")
            first = self.welcome is None
            self.welcome, self.version = msg, msg.version
            self._lockstep = msg.mode == "lockstep"
            self._last_seq = -1
            self._skip_pending()  # the old session's frame: never handed out, still logged
            self._last_rx = now
            self.replaced = False
            self.counts["welcome"] += 1
            if first:
                log.info(
                    "controller: connected to %s at %s (%s, %s)",
                    msg.name,
                    self.endpoint,
                    msg.kind,
                    msg.mode,
                )
            self._record("welcome", d)
            return
        if isinstance(msg, P.Error):
            self.last_error = msg
            self.counts[f"error_{msg.code}"] += 1
            if msg.code == "hello_required":
                if now - self._last_hello >= 0.05:
                    self._say_hello(now)
            elif msg.code == "replaced":
                log.warning("controller: another controller took over the robot: %s", msg.message)
                self.welcome = None
                self.replaced = True
            else:
                log.warning("controller: the robot side says %s: %s", msg.code, msg.message)
                if msg.code == "version":
                    self.welcome = None
            return
        if self.welcome is None:
            raise P.BadMessage("peer", f"a {type(msg).__name__.lower()} before the welcome")
        self._last_rx = now
        if isinstance(msg, P.Frame):
            self._on_frame(msg, data, now)
        elif isinstance(msg, P.Status):
            self.last_status = msg
            self.motors_stopped = msg.motors_stopped
            self.counts["status"] += 1
            log.info(
                "controller: robot side reports motors %s (%s)",
                "stopped" if msg.motors_stopped else "running",
                msg.reason,
            )
            self._record("status", d)
        elif isinstance(msg, P.Ping):
            self._send(P.Pong(msg.seq, msg.t, self.drops.total))
        elif isinstance(msg, P.Pong):
            self.last_pong = msg

    def _on_frame(self, msg: P.Frame, data: bytes, now: float) -> None:
        """A frame in session: the newest waits to be handed out; one out of order is bad."""
        self._last_rx = now
        if msg.sensor.seq <= self._last_seq:
            raise P.BadMessage("order", f"frame {msg.sensor.seq} after {self._last_seq}")
        self._skip_pending()
        self._pending = msg
        self._pending_bytes = data
        self._last_seq = msg.sensor.seq
        self.motors_stopped = msg.sensor.motors_stopped

    def attach_recorder(self, recorder) -> None:
        """Log to ``recorder`` from now on, after everything kept since the driver opened
        (with ``keep_for_recorder``): nothing the link delivered is missing from the log."""
        for kind, d in self._early or ():
            recorder.record(kind, d)
        if self.counts["early_dropped"]:
            recorder.record("event", {"event": "early_dropped", "n": self.counts["early_dropped"]})
        self._early = None
        self.recorder = recorder

    def note(self, kind: str, make: Callable[[], dict]) -> None:
        """Log a record that ``make`` builds, called only if something is being logged: the
        controller's own (a ``decision``: ``tribots/runtime/decision_record.py``), and the
        driver's of what it sends and receives."""
        if self.recorder is not None or self._early is not None:
            self._record(kind, make())

    def _record(self, kind: str, d: dict) -> None:
        if self.recorder is not None:
            self.recorder.record(kind, d)
        elif self._early is not None:
            if len(self._early) < EARLY_RECORDS_MAX:
                self._early.append((kind, d))
            else:
                self.counts["early_dropped"] += 1

    def _record_received(self, kind: str, data: bytes) -> None:
        """Log the map a message came as, unpacked only if something is logged."""
        self.note(kind, lambda: P.unpack(data))

    def _skip_pending(self) -> None:
        """Drop the frame waiting to be handed out, counted and recorded as skipped."""
        if self._pending is None:
            return
        self.counts["superseded"] += 1
        self._record_received("frame_skipped", self._pending_bytes)
        self._pending = None

    def _service_due(self, now: float) -> float:
        """When :meth:`_service` next has something to do if nothing arrives: a hello while
        stale, else the link going stale or a ping."""
        if self._stale_at(now):
            return self._last_hello + self.hello_interval
        return min(self._last_rx + self.link_timeout, self._last_tx + self.heartbeat_s)

    def _service(self, now: float) -> None:
        """Hello while there is no fresh session, pings while idle, stale bookkeeping."""
        stale = self._stale_at(now)
        if stale:
            if self._stale_since is None:
                self._stale_since = now
            if not self._was_stale:
                self.counts["stale"] += 1
                log.warning(
                    "controller: link stale: nothing from the robot side for %.0f ms",
                    (now - self._last_rx) * 1000,
                )
                self._record("event", {"event": "stale"})
            if not self.replaced and now - self._last_hello >= self.hello_interval:
                if now - self._stale_since >= self.rebuild_after:
                    self._rebuild()
                    self._stale_since = now
                self._say_hello(now)
        else:
            if self._was_stale:
                log.info("controller: link fresh")
                self._record("event", {"event": "fresh"})
            self._stale_since = None
            if now - self._last_tx >= self.heartbeat_s:
                self.ping()
        self._was_stale = stale
