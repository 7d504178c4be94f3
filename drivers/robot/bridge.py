"""The robot side of the link: a ZeroMQ ROUTER that serves one controller, with a motor
watchdog (:mod:`drivers.robot.watchdog`) and a pluggable backend (:mod:`drivers.robot.backends`:
the simulator, the motor boards, a dummy).

The bridge binds (loopback only unless told otherwise), answers a ``hello`` with a ``welcome``,
and from then on sends that controller a ``frame`` every cycle (``realtime``) or one frame per
command (``lockstep``). The newest valid command is carried out; if none has arrived for
``watchdog_s`` (100 ms) the motors stop at once and a ``status`` says so; the next valid
command starts them again. Every message is validated; a bad one is dropped, counted (the
count is in every ``pong``) and logged, and the bridge goes on. See ``docs/protocol.md``.

Run one with a backend of your own: ``python -m drivers.robot --backend MODULE:FACTORY``
(the command line is :mod:`drivers.robot.__main__`).
"""

import gc
import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable

import zmq

from drivers import protocol as P
from drivers.link_socket import LinkPoller, LinkSocket, link_socket
from drivers.robot.backends import Backend, ResetUnsupported, SensorsUnavailable
from drivers.robot.watchdog import MotorWatchdog
from drivers.security import (
    ServerKeys,
    apply_server_keys,
    check_bind_endpoint,
    configure,
    start_authenticator,
)
from tribots.core.collection import collection_paused
from tribots.core.constants import CYCLE_DT
from tribots.core.types import DriveCommand

log = logging.getLogger(__name__)

MAX_DRAIN = 256
"""Messages handled in one go before the bridge looks at its clock again."""
STRANGER_BUDGET = 8
"""Messages from anyone but the controller in session decoded per drain (hellos, a takeover)."""
STRANGER_MAX_BYTES = 512
"""A hello is under 200 bytes; a stranger's message larger than this is dropped unread."""
_STRANGER_DROPPED = P.BadMessage("peer", "a stranger's message beyond its budget, unread")
GC_EVERY = 50
"""Messages received between two collections of the young generations (every fiftieth one, of
everything since serving began), made once they are handled (a command's frame has gone out):
in real time in the cycle's idle time, in lockstep while the controller decides. Automatic
collection is off while the bridge serves, and what start-up made (a simulator's compiled
kernels) is frozen, never walked."""


class Bridge:
    """One robot-side peer on one endpoint; ``run`` serves until stopped."""

    def __init__(
        self,
        backend: Backend,
        endpoint: str,
        *,
        mode: str = "realtime",
        curve: ServerKeys | None = None,
        allow_remote: bool = False,
        name: str | None = None,
        cycle_s: float = CYCLE_DT,
        watchdog_s: float = P.WATCHDOG_S,
        heartbeat_s: float = P.HEARTBEAT_S,
        manage_gc: bool = True,
    ) -> None:
        if mode not in P.MODES:
            raise ValueError(f"mode must be one of {P.MODES}, got {mode!r}")
        self.backend = backend
        self.endpoint = check_bind_endpoint(endpoint, allow_remote)
        self.mode = mode
        self.curve = curve
        self.name = name or f"tribots-bridge/{backend.name}"
        self.cycle_s = cycle_s
        self.heartbeat_s = heartbeat_s
        self.manage_gc = manage_gc
        """Collect garbage at the moments of :data:`GC_EVERY`, not when the interpreter would."""
        self._to_gc = GC_EVERY
        self._gcs = 0
        self.watchdog = MotorWatchdog(watchdog_s)
        self.drops = P.DropCounter("bridge", log)
        self.bad_out = P.DropCounter("bridge", log)
        self.counts: Counter[str] = Counter()
        self.peer: bytes | None = None
        self.peer_name = ""
        self.peer_truth = False
        self.version = P.PROTOCOL_VERSION
        self.cmd: P.Command | None = None
        self.held: DriveCommand | None = None
        """The command the motors carry out (None before the first one)."""
        self.frame_seq = 0
        self.ping_seq = 0
        self.last_tx = 0.0
        self.last_rx = 0.0
        self._hello_required_sent: dict[bytes, float] = {}
        self._stranger_budget = STRANGER_BUDGET
        self.ctx: zmq.Context | None = None
        self.sock: LinkSocket | None = None
        self._poller: zmq.Poller | None = None
        self._auth = None
        self.bound: str | None = None
        self.t0 = time.monotonic()

    # ------------------------------------------------------------------ lifetime

    def open(self) -> str:
        """Bind; returns the endpoint actually bound (a ``*`` port resolved)."""
        self.ctx = zmq.Context()
        sock = None
        try:
            if self.curve is not None:
                self._auth = start_authenticator(self.ctx, self.curve)
            sock = link_socket(self.ctx, zmq.ROUTER)
            configure(sock)
            if self.curve is not None:
                apply_server_keys(sock, self.curve)
            sock.bind(self.endpoint)
        except BaseException:
            # a socket that never bound still holds the context: close it, or term() waits
            if sock is not None:
                sock.close(0)
            self.close()
            raise
        self.sock = sock
        self._poller = LinkPoller()
        self._poller.register(sock, zmq.POLLIN)
        self.bound = sock.getsockopt_string(zmq.LAST_ENDPOINT)
        log.info(
            "bridge %s serving on %s (%s, %s%s)",
            self.name,
            self.bound,
            self.mode,
            self.backend.kind,
            ", CurveZMQ" if self.curve else "",
        )
        return self.bound

    def close(self) -> None:
        if self.sock is not None:
            try:
                self.backend.stop()
            except Exception:  # noqa: BLE001 - closing must not fail
                log.exception("bridge: stopping the motors at close failed")
            self.sock.close(0)
            self.sock = None
            self._poller = None
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        if self.ctx is not None:
            self.ctx.term()
            self.ctx = None

    def __enter__(self) -> "Bridge":
        if self.sock is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ serving

    def run(
        self,
        stop: threading.Event | None = None,
        max_seconds: float | None = None,
        on_ready: Callable[[str], None] | None = None,
    ) -> dict:
        """Serve until ``stop`` is set or ``max_seconds`` pass; returns the statistics."""
        if self.sock is None:
            self.open()
        assert self.sock is not None and self.bound is not None
        if on_ready is not None:
            on_ready(self.bound)
        with collection_paused(self.manage_gc):
            return self._serve(stop, max_seconds)

    def _serve(self, stop: threading.Event | None, max_seconds: float | None) -> dict:
        start = time.monotonic()
        end = start + max_seconds if max_seconds is not None else math.inf
        next_tick = start + self.cycle_s
        while (stop is None or not stop.is_set()) and time.monotonic() < end:
            now = time.monotonic()
            if self.mode == "realtime" and now >= next_tick:
                self._tick(now)
                next_tick += self.cycle_s
                if next_tick <= now:  # fell behind by a whole cycle: skip, never burst
                    missed = int((now - next_tick) / self.cycle_s) + 1
                    self.counts["overrun_cycles"] += missed
                    next_tick += missed * self.cycle_s
                continue
            wake = min(now + 0.05, end)
            if self.mode == "realtime":
                wake = min(wake, next_tick)
            d = self.watchdog.deadline()
            if d is not None:
                wake = min(wake, d)
            if self.peer is not None:
                wake = min(wake, self.last_tx + self.heartbeat_s)
            parts = self._receive_within(max(0, math.ceil((wake - now) * 1000)))
            if parts is not None:
                self._drain(parts)
                if self.manage_gc and self._to_gc <= 0:
                    self._collect()
            now = time.monotonic()
            self._check_watchdog(now)
            if self.peer is not None and now - self.last_tx >= self.heartbeat_s:
                self._heartbeat(now)
        return self.stats()

    def stats(self) -> dict:
        return {
            "endpoint": self.bound,
            "mode": self.mode,
            "frames_sent": self.counts["frame"],
            "commands": self.counts["cmd"],
            "hellos": self.counts["hello"],
            "watchdog_stops": self.watchdog.trips,
            "motors_stopped": self.watchdog.stopped,
            "dropped": self.drops.as_dict(),
            "counts": dict(self.counts),
        }

    # ------------------------------------------------------------------ cycle

    def _tick(self, now: float) -> None:
        """Realtime: carry out the held command for one cycle, then send the frame."""
        self._check_watchdog(now)
        if self.peer is None:
            return  # nobody to serve: a simulator holds still, a robot's motors are stopped
        self._step()
        self._send_frame()

    def _step(self) -> None:
        cmd = None if self.watchdog.stopped else self.held
        try:
            self.backend.step(cmd)
        except Exception:  # noqa: BLE001 - a failing backend must not kill the link
            self.counts["backend_errors"] += 1
            log.exception("bridge: the backend failed to carry out a command; stopping motors")
            self._stop_motors("watchdog")

    def _check_watchdog(self, now: float) -> None:
        if self.watchdog.check(now):
            since = now - (self.watchdog.last_feed or now)
            log.warning(
                "bridge: watchdog: no valid command for %.0f ms, motors stopped",
                since * 1000,
            )
            self._backend_stop()
            self._send_status("watchdog")

    def _backend_stop(self) -> None:
        try:
            self.backend.stop()
        except Exception:  # noqa: BLE001
            self.counts["backend_errors"] += 1
            log.exception("bridge: the backend failed to stop the motors")

    def _stop_motors(self, reason: str) -> None:
        if self.watchdog.force_stop():
            self._backend_stop()
            self._send_status(reason)

    # ------------------------------------------------------------------ sending

    def _send(self, ident: bytes, msg: P.Message | bytes) -> bool:
        """Send ``msg`` (a message, or a frame's bytes) without blocking."""
        assert self.sock is not None
        if type(msg) is bytes:
            data = msg
        else:
            try:
                data = P.encode(msg, self.version)
            except ValueError as e:
                self._refused(e)
                return False
        try:
            self.sock.send_multipart([ident, data], flags=zmq.NOBLOCK)
        except zmq.Again:
            self.counts["send_dropped"] += 1
            return False
        except zmq.ZMQError as e:
            self.counts["send_errors"] += 1
            log.warning("bridge: send failed: %s", e)
            return False
        if ident == self.peer:
            self.last_tx = time.monotonic()
        return True

    def _refused(self, e: ValueError) -> None:
        """A message this side would have sent but the other side would drop: counted."""
        self.counts["invalid_outgoing"] += 1
        self.bad_out.drop(P.BadMessage("outgoing", str(e)), "this side (not sent)")

    def _send_frame(self) -> None:
        if self.peer is None:
            return
        try:
            r = self.backend.read(self.peer_truth)
        except SensorsUnavailable as e:  # no frame this cycle: said once, then counted
            if not self.counts["sensors_unavailable"]:
                log.warning("bridge: no frame: %s (counted from now on)", e)
            self.counts["sensors_unavailable"] += 1
            return
        except Exception:  # noqa: BLE001
            self.counts["backend_errors"] += 1
            log.exception("bridge: the backend failed to read the sensors")
            return
        cmd_seq = self.cmd.seq if self.cmd is not None else -1
        truth = r.truth if self.peer_truth else None
        try:
            data = P.encode_frame(
                self.frame_seq, r.t, r.robot_pose, r.odometry, r.ball, self.watchdog.stopped,
                cmd_seq, r.episode, truth, self.version,
            )  # fmt: skip
        except ValueError as e:  # a reading that is no number, as encoding a frame refuses it
            self._refused(e)
            return
        if self._send(self.peer, data):
            self.frame_seq += 1
            self.counts["frame"] += 1

    def _collect(self) -> None:
        """The young generations, or every fiftieth time everything since serving began."""
        self._to_gc = GC_EVERY
        self._gcs += 1
        gc.collect(2 if self._gcs % 50 == 0 else 1)

    def _send_status(self, reason: str) -> None:
        if self.peer is None:
            return
        cmd_seq = self.cmd.seq if self.cmd is not None else -1
        self._send(self.peer, P.Status(self._now(), self.watchdog.stopped, reason, cmd_seq))

    def _heartbeat(self, now: float) -> None:
        assert self.peer is not None
        self.ping_seq += 1
        self._send(self.peer, P.Ping(self.ping_seq, self._now()))

    def _now(self) -> float:
        return time.monotonic() - self.t0

    # ------------------------------------------------------------------ receiving

    def _receive_within(self, timeout_ms: int) -> list[bytes] | None:
        """A message, waiting for it at most ``timeout_ms`` (0: only one already there); None
        if none came (:meth:`~drivers.link_socket.LinkSocket.recv_within`)."""
        assert self.sock is not None
        try:
            return self.sock.recv_within(timeout_ms, routed=True)
        except zmq.ZMQError as e:
            log.warning("bridge: receive failed: %s", e)
            return None

    def _drain(self, first: list[bytes] | None = None) -> None:
        """Handle ``first`` (a message just received) and what else has arrived, at most
        ``MAX_DRAIN`` messages. Whether another one waits is asked of the poller: a refused
        receive (``zmq.Again``) costs twice a poll here. After a command answered with its
        frame in lockstep it is not asked: the controller waits for that frame, so nothing
        more is there but by chance, and the run loop's receive, next, finds that at once."""
        assert self.sock is not None and self._poller is not None
        self._stranger_budget = STRANGER_BUDGET
        more = self._poller.poll
        for _ in range(MAX_DRAIN):
            if first is not None:
                parts, first = first, None
            else:
                try:
                    parts = self.sock.recv_routed(zmq.NOBLOCK)
                except zmq.Again:
                    return
                except zmq.ZMQError as e:
                    log.warning("bridge: receive failed: %s", e)
                    return
            t_rx = time.monotonic()  # the stamp of arrival: what the watchdog counts from
            self._to_gc -= 1
            ident = parts[0]
            if not self._admit(ident, parts):
                self.drops.drop(_STRANGER_DROPPED)
                continue
            if len(parts) != 2:
                self.drops.drop(
                    P.BadMessage("multipart", f"{len(parts) - 1} parts, a message is one"),
                    self._who(ident),
                )
                continue
            try:
                if self._handle(ident, parts[1], t_rx):
                    return  # answered in lockstep: see below
            except P.BadMessage as e:
                self.drops.drop(e, self._who(ident))
            if not more(0):
                return

    def _admit(self, ident: bytes, parts: list[bytes]) -> bool:
        """Whether a message is worth decoding. The session's controller: always. Anyone
        else can only be saying hello, which is small: a larger message, or more than
        ``STRANGER_BUDGET`` messages from strangers in one drain, is dropped unread, so that a
        flood costs the session a receive and a comparison per message."""
        if ident == self.peer:
            return True
        if self._stranger_budget <= 0 or len(parts) != 2 or len(parts[1]) > STRANGER_MAX_BYTES:
            return False
        self._stranger_budget -= 1
        return True

    def _who(self, ident: bytes) -> str:
        if ident == self.peer:
            return f"controller {self.peer_name!r}"
        return f"peer {ident.hex()}"

    def _handle(self, ident: bytes, data: bytes, now: float) -> bool:
        """One message received at ``now`` (its arrival, not the time it is handled: with a
        backlog the two differ, and a command must not keep the motors alive longer). True
        if it was a command of the controller in session answered with a frame (lockstep)."""
        msg = P.decode(data, accept=P.ROBOT_ACCEPTS, version=self.version)
        if type(msg) is P.Command and ident == self.peer:  # the message of every cycle
            self.last_rx = now
            return self._on_command(msg, now)
        if isinstance(msg, P.Hello):
            self._on_hello(ident, msg)
            return
        if ident != self.peer:
            last = self._hello_required_sent.get(ident, -math.inf)
            if now - last >= 0.1:
                if len(self._hello_required_sent) > 64:
                    self._hello_required_sent.clear()
                self._hello_required_sent[ident] = now
                self._send(ident, P.Error("hello_required", "say hello first"))
            raise P.BadMessage("peer", f"a {type(msg).__name__.lower()} before hello")
        self.last_rx = now
        if isinstance(msg, P.Command):
            return self._on_command(msg, now)
        if isinstance(msg, P.Ping):
            self.counts["ping"] += 1
            self._send(ident, P.Pong(msg.seq, msg.t, self.drops.total))
        elif isinstance(msg, P.Pong):
            self.counts["pong"] += 1
        elif isinstance(msg, P.Reset):
            self._on_reset(ident, msg)
        elif isinstance(msg, P.Bye):
            self.counts["bye"] += 1
            log.info("bridge: controller %r said bye; motors stop", self.peer_name)
            self._stop_motors("bye")
            self.peer = None
        return False

    def _on_hello(self, ident: bytes, msg: P.Hello) -> None:
        v = P.pick_version(msg.versions)
        if v is None:
            self._send(
                ident,
                P.Error(
                    "version",
                    f"no common protocol version: offered {list(msg.versions)}",
                    P.SUPPORTED_VERSIONS,
                ),
            )
            raise P.BadMessage("version", f"hello offers versions {list(msg.versions)} only")
        self.counts["hello"] += 1
        if self.peer is not None and ident != self.peer:
            log.warning(
                "bridge: controller %r replaces %r; motors stop until it commands",
                msg.name,
                self.peer_name,
            )
            self._send(self.peer, P.Error("replaced", f"controller {msg.name!r} took over"))
            self._stop_motors("replaced")
            self.cmd = None
        elif self.peer is None:
            log.info("bridge: controller %r connected", msg.name)
            self.cmd = None
        self.peer, self.peer_name, self.peer_truth, self.version = ident, msg.name, msg.truth, v
        self.last_rx = time.monotonic()
        b = self.backend
        self._send(
            ident,
            P.Welcome(
                version=v,
                name=self.name,
                kind=b.kind,
                mode=self.mode,
                cycle_s=self.cycle_s,
                watchdog_s=self.watchdog.timeout,
                heartbeat_s=self.heartbeat_s,
                max_bytes=P.MAX_MESSAGE_BYTES,
                a_max=b.a_max,
                capabilities=tuple(b.capabilities),
                sim=b.sim_info,
            ),
        )
        self._send_frame()

    def _on_command(self, msg: P.Command, now: float) -> bool:
        """Carry out a command; True if answered with a frame now (lockstep)."""
        if self.cmd is not None and msg.seq <= self.cmd.seq:
            raise P.BadMessage("order", f"command seq {msg.seq} after {self.cmd.seq}")
        self.counts["cmd"] += 1
        self.cmd = msg
        self.held = msg.cmd
        if self.watchdog.feed(now):
            log.info("bridge: valid command again, motors run")
            self._send_status("command")
        if self.mode == "lockstep":
            self._step()
            self._send_frame()
            return True
        return False

    def _on_reset(self, ident: bytes, msg: P.Reset) -> None:
        self.counts["reset"] += 1
        if msg.state is not None and msg.case is not None:
            # well-formed but contradictory: answered, so the controller is not left waiting
            err = "give 'state' or 'case', not both"
            self._send(ident, P.Error("bad_reset", err, ref_seq=msg.seq))
            return
        try:
            self.backend.reset(msg)
        except ResetUnsupported as e:
            self._send(ident, P.Error("unsupported", str(e)[: P.MAX_STR], ref_seq=msg.seq))
            return
        except ValueError as e:
            self._send(ident, P.Error("bad_reset", str(e)[: P.MAX_STR], ref_seq=msg.seq))
            return
        # a new episode starts from rest of the drive: zero acceleration until commanded
        self.held = DriveCommand(0.0, 0.0)
        self._send_frame()
