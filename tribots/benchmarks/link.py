"""``tribots bench link``: round-trip time of the link, frame -> command -> next frame.

For each transport (tcp on loopback, ipc) with and without CurveZMQ a ``tribots sim serve
--lockstep`` process is started; a :class:`drivers.client.Driver` in this process answers each
frame with a command, and the time from sending the command to receiving the frame it caused
is one round trip: both directions of the link, encoding and validation on both sides, and one
simulator cycle. Episodes that end are reset (not timed). Garbage is collected as the control
loop collects it (:mod:`tribots.runtime.loop`): start-up frozen, automatic collection off, the
young generations collected between the turns below, untimed; the bridge collects its own
just after a frame has gone out (:data:`drivers.robot.bridge.GC_EVERY`).

Each is set beside its floor (``*_bare_rtt_us_*``, :mod:`tribots.benchmarks.transport_floor`):
a bare pyzmq DEALER/ROUTER round trip of messages of the same sizes on the same transport,
socket options and CurveZMQ setting, timed in turns with the link in the same run (this
machine's speed varies from minute to minute). ``rtt_p99_over_bare`` is the one over the other
(tcp without curve, the link's default); the target is at most 2 (:data:`LINK_TARGETS`).
On a loaded machine the wall-clock tails are the scheduler's more than the link's, so the CPU
both sides spend per round trip is given too (``*_cpu_us_per_rtt``, this process's and the
server's, beside the floor's): the link's own cost, whatever the load.

The flood figures (``flood_*``, :func:`bench_flood`; issue 12, defect 9) measure what a stranger
on the same port costs the session: a realtime bridge process (dummy backend), this process
its controller answering every frame, and a third process flooding the port with small
commands, never saying hello. The controller's frame interval (p50, p99) and the watchdog
stops it is told of are measured without the stranger (the floor, before and after) and with
it, in the same run; ``flood_interval_p99_ratio`` is the one over the other.
"""

import gc
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zmq

from drivers import protocol as P
from drivers.client import Driver
from drivers.process import Peer, bridge_argv, sim_serve_argv
from drivers.security import configure, generate_keys, load_client_keys
from drivers.steps import DriveAtBall
from tribots.benchmarks.transport_floor import BareClient, echo_argv
from tribots.core.collection import collection_paused
from tribots.core.types import DriveCommand

FLOOD_TARGETS = {"interval_p99_ratio_max": 1.5, "watchdog_trips_max": 0}
"""A flood must cost the session next to nothing: its frame interval's p99 within 1.5 times
the quiet one's, and no watchdog stop."""


BARE_BLOCK = 100
"""Round trips timed in a row before switching between the link and its bare floor: the two
take turns, so that a change of the machine's load falls on both alike."""

LINK_TARGETS = {"rtt_p99_over_bare_max": 2.0}
"""The link may cost at most its transport again: the round trip's p99 within twice that of a
bare DEALER/ROUTER round trip of the same messages (issue 13, part 3)."""


@dataclass
class _Measured:
    """One transport's round trips (s) and the CPU they took (s), the link's and the floor's."""

    rtts: list[float] = field(default_factory=list)
    bare: list[float] = field(default_factory=list)
    unanswered: int = 0
    cpu: float = 0.0
    """This process's CPU in the timed round trips of the link, then the server's added."""
    bare_cpu: float = 0.0
    bare_lost: int = 0
    """The floor's round trips never answered (sent again, left out of ``bare``)."""


def process_cpu_s(pid: int) -> float:
    """CPU time (user + system, all threads) of process ``pid`` so far; NaN if unknown (not
    Linux). In clock ticks (10 ms): read over a whole measurement, not one round trip."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return math.nan


def _measure(
    endpoint: str,
    keys,
    samples: int,
    warmup: int,
    floor: Callable[[bytes, bytes, Callable[[], None]], Any],
    server_pid: int,
) -> _Measured:
    """Round trips of the link, and those of the bare floor taking turns with them (``floor``
    is given the first command's and frame's bytes and what to call while its echo starts (the
    driver's reading), and returns a context manager giving a
    started :class:`~tribots.benchmarks.transport_floor.BareClient` and its echo's pid);
    the commands never answered (at most a few: a second welcome, to a hello repeated while
    the server was slow to answer the first, makes the driver skip the frame waiting; the
    next command is answered); and the CPU each took on both sides (the server's includes the
    resets between episodes and its heartbeats)."""
    step = DriveAtBall()
    m = _Measured()
    rtts, bare = m.rtts, m.bare
    cpu = time.process_time
    with Driver(endpoint, curve=keys, name="bench") as d:
        frame = d.wait_frame(20.0)
        if frame is None:
            raise RuntimeError(f"no frame from {endpoint}")
        cmd_bytes = P.encode(P.Command(1, step(frame.sensor), frame.sensor.seq, 1.0), d.version)
        latest = [frame]

        def keep_reading() -> None:
            """The link read while the floor's echo starts (a second or more): a driver left
            unread that long fills its queue, ZeroMQ's heartbeat drops the connection and
            the first command goes out on a new one, answered ``hello_required``."""
            f = d.poll(0.0)
            if f is not None:
                latest[0] = f

        with floor(cmd_bytes, P.encode(frame, d.version), keep_reading) as (client, echo_pid):
            frame = latest[0]
            server0, echo0 = process_cpu_s(server_pid), process_cpu_s(echo_pid)
            end = time.monotonic() + 120.0
            with collection_paused(collect_first=True):  # as the control loop runs
                while len(rtts) < samples + warmup and time.monotonic() < end:
                    if len(rtts) % BARE_BLOCK == 0 and len(bare) <= len(rtts):
                        gc.collect(1)
                        c0 = cpu()
                        bare += client.round_trips(BARE_BLOCK)  # the floor's turn
                        m.bare_cpu += cpu() - c0
                        m.bare_lost = client.lost
                    if frame.episode is not None and frame.episode.outcome != "running":
                        r = d.reset()
                        f = d.wait_frame(
                            5.0, lambda f, r=r: f.episode is not None and f.episode.reset_seq == r
                        )
                        if f is None:
                            raise RuntimeError("reset not answered")
                        frame = f
                        continue
                    cmd = step(frame.sensor)
                    c0 = cpu()
                    t0 = time.perf_counter()
                    seq = d.send(cmd, frame.sensor.seq)
                    f = d.wait_frame(5.0, lambda f, s=seq: f.cmd_seq == s)
                    t1 = time.perf_counter()
                    m.cpu += cpu() - c0
                    if f is None:
                        m.unanswered += 1
                        if m.unanswered > 5 or d.last_frame is None:
                            raise RuntimeError(f"no frame answered command {seq}")
                        frame = d.last_frame
                        continue
                    rtts.append(t1 - t0)
                    frame = f
            m.cpu += process_cpu_s(server_pid) - server0
            m.bare_cpu += process_cpu_s(echo_pid) - echo0
    m.rtts, m.bare = rtts[warmup:], bare[warmup:]
    return m


def _pct(us: np.ndarray) -> dict[str, float]:
    return {
        "p50": float(np.percentile(us, 50)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


def bench_link(
    samples: int = 10_000,
    warmup: int = 200,
    flood_seconds: float | None = 10.0,
    transports: tuple[str, ...] = ("tcp", "ipc"),
    curves: tuple[bool, ...] = (False, True),
) -> dict:
    """Round-trip times in microseconds (p50, p99, max) per transport, with and without curve,
    each beside its bare floor (:mod:`tribots.benchmarks.transport_floor`) measured in turns
    with it; and the cost of a stranger's flood to the session (:func:`bench_flood`; None:
    not measured). The headline keys are tcp's without curve, the first measured if absent."""
    tmp = tempfile.mkdtemp(prefix="tblink")
    out: dict = {}
    try:
        keydir = os.path.join(tmp, "keys")
        generate_keys(keydir)
        client = load_client_keys(keydir)
        for transport in transports:
            for curve in curves:
                ep = "tcp://127.0.0.1:*" if transport == "tcp" else f"ipc://{tmp}/link.sock"
                bare_ep = "tcp://127.0.0.1:*" if transport == "tcp" else f"ipc://{tmp}/bare.sock"
                keys = client if curve else None
                extra = ["--curve", keydir] if curve else []
                extra += ["--max-seconds", "300"]

                @contextmanager
                def floor(
                    cmd: bytes, frame: bytes, meanwhile, bare_ep=bare_ep, curve=curve, keys=keys
                ):
                    argv = echo_argv(bare_ep, len(frame), keydir if curve else "")
                    with Peer(argv, wait=False) as echo:
                        with BareClient(echo.wait_ready(meanwhile), cmd, keys) as c:
                            yield c, echo.proc.pid

                with Peer(sim_serve_argv(ep, extra=extra)) as peer:
                    m = _measure(peer.endpoint, keys, samples, warmup, floor, peer.proc.pid)
                name = transport + ("_curve" if curve else "")
                out[f"{name}_unanswered"] = m.unanswered
                out[f"{name}_bare_lost"] = m.bare_lost
                us, bare = np.array(m.rtts) * 1e6, np.array(m.bare) * 1e6
                for k, v in _pct(us).items():
                    out[f"{name}_rtt_us_{k}"] = v
                for k, v in _pct(bare).items():
                    out[f"{name}_bare_rtt_us_{k}"] = v
                for q in ("p50", "p99"):
                    out[f"{name}_rtt_{q}_over_bare"] = out[f"{name}_rtt_us_{q}"] / max(
                        out[f"{name}_bare_rtt_us_{q}"], 1e-9
                    )
                n, nb = len(m.rtts) + warmup, len(m.bare) + warmup
                out[f"{name}_cpu_us_per_rtt"] = m.cpu / n * 1e6
                out[f"{name}_bare_cpu_us_per_rtt"] = m.bare_cpu / nb * 1e6
                out[f"{name}_cpu_over_bare"] = m.cpu / n / max(m.bare_cpu / nb, 1e-12)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    head = "tcp" if "tcp_rtt_us_p99" in out else transports[0] + ("_curve" if curves[0] else "")
    ratio = out[f"{head}_rtt_p99_over_bare"]
    flood = bench_flood(flood_seconds) if flood_seconds is not None else {}
    return {
        "rtt_us_p99": out[f"{head}_rtt_us_p99"],
        "rtt_us_p50": out[f"{head}_rtt_us_p50"],
        "bare_rtt_us_p99": out[f"{head}_bare_rtt_us_p99"],
        "bare_rtt_us_p50": out[f"{head}_bare_rtt_us_p50"],
        "rtt_p99_over_bare": ratio,
        "rtt_p50_over_bare": out[f"{head}_rtt_p50_over_bare"],
        "cpu_us_per_rtt": out[f"{head}_cpu_us_per_rtt"],
        "bare_cpu_us_per_rtt": out[f"{head}_bare_cpu_us_per_rtt"],
        "cpu_over_bare": out[f"{head}_cpu_over_bare"],
        "targets_met": {
            "rtt_p99_over_bare": bool(ratio <= LINK_TARGETS["rtt_p99_over_bare_max"]),
        },
        **out,
        "samples": samples,
        "server": "tribots sim serve --lockstep --preset lattice (a separate process)",
        "measures": "command sent -> the frame it caused received, on the controller",
        "bare": "pyzmq DEALER -> ROUTER echo (a separate process) -> DEALER, the same sizes, "
        "transport, socket options and CurveZMQ setting, in turns with the link",
        "headline": head,
        **{f"flood_{k}": v for k, v in flood.items()},
        "cores": os.cpu_count(),
        "load_1min": os.getloadavg()[0],
    }


# ----------------------------------------------------------------------------- the flood


def stranger_flood(endpoint: str, seconds: float, rate: float) -> dict[str, Any]:
    """Flood ``endpoint`` for ``seconds`` with small commands at about ``rate`` a second,
    never saying hello (what a stranger on the port could do). Prints ``flooding`` when it
    starts and its counts as one JSON line when done; run as a process of its own
    (:func:`bench_flood`), so that its sending takes nothing from the controller's process."""
    ctx = zmq.Context()
    sock = ctx.socket(zmq.DEALER)
    configure(sock, hwm=10_000)
    sock.connect(endpoint)
    data = P.encode(P.Command(10**6, DriveCommand(4.0, 0.0), 0, 0.0))
    batch_s = 0.002
    per_batch = max(1, round(rate * batch_s))
    sent = refused = 0
    print("flooding", flush=True)
    cpu0, t0 = time.process_time(), time.monotonic()
    end, next_batch = t0 + seconds, t0
    while (now := time.monotonic()) < end:
        if now < next_batch:
            time.sleep(next_batch - now)
            continue
        for _ in range(per_batch):
            try:
                sock.send(data, zmq.NOBLOCK)
                sent += 1
            except zmq.Again:
                refused += 1  # the queue to the bridge is full: the rest of the batch too
        next_batch = max(next_batch + batch_s, now)  # fallen behind: go on, never burst
    out = {
        "sent": sent,
        "refused": refused,
        "seconds": time.monotonic() - t0,
        "cpu_s": time.process_time() - cpu0,
        "bytes": len(data),
    }
    print(json.dumps(out), flush=True)
    sock.close(0)
    ctx.term()
    return out


class _Told:
    """A recorder for the driver that only counts what it is told: the watchdog stops the
    bridge reports (status messages with reason ``watchdog``)."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def record(self, kind: str, message: dict[str, Any], t: float | None = None) -> None:
        self.counts[kind] += 1
        if kind == "status" and message.get("reason") == "watchdog":
            self.counts["watchdog"] += 1

    def close(self) -> None:
        pass


def _answer(d: Driver, until: Callable[[], bool], timeout: float) -> list[float]:
    """Answer each frame with a command until ``until()`` or ``timeout``; the times (perf
    counter) the frames came, for the intervals."""
    arrivals: list[float] = []
    end = time.monotonic() + timeout
    while not until() and time.monotonic() < end:
        f = d.wait_frame(0.2)
        if f is not None:
            arrivals.append(time.perf_counter())
            d.send(DriveCommand(0.0, 0.0), f.sensor.seq)
    return arrivals


def _bridge_dropped(d: Driver) -> int:
    """The bridge's count of dropped messages, from the pong to a ping (answering frames)."""
    seq = d.ping()
    if seq is None:
        raise RuntimeError("the ping did not leave")
    _answer(d, lambda: d.last_pong is not None and d.last_pong.seq >= seq, 5.0)
    if d.last_pong is None or d.last_pong.seq < seq:
        raise RuntimeError("no pong from the bridge")
    return d.last_pong.dropped


def _phase(d: Driver, told: _Told, seconds: float) -> tuple[np.ndarray, int, int]:
    """``seconds`` of the session: frame intervals (ms), watchdog stops told, frames skipped."""
    w0, s0 = told.counts["watchdog"], d.counts["superseded"]
    end = time.monotonic() + seconds
    arrivals = _answer(d, lambda: time.monotonic() >= end, seconds + 1.0)
    gaps = np.diff(np.array(arrivals)) * 1e3
    return gaps, told.counts["watchdog"] - w0, d.counts["superseded"] - s0


def bench_flood(seconds: float = 10.0, rate: float = 50_000.0) -> dict[str, Any]:
    """The session's frame interval and watchdog stops without and with a stranger flooding
    its port at ``rate`` messages a second for ``seconds`` (quiet: ``seconds / 2`` before and
    after). A realtime bridge process (dummy backend, 40 ms cycle) on loopback tcp."""
    told = _Told()
    with Peer(bridge_argv("tcp://127.0.0.1:*")) as bridge:
        with Driver(bridge.endpoint, name="bench", recorder=told) as d:
            if d.wait_frame(20.0) is None:
                raise RuntimeError(f"no frame from {bridge.endpoint}")
            _answer(d, lambda: False, 1.0)  # settle
            quiet_a, trips_a, skip_a = _phase(d, told, seconds / 2)
            dropped0 = _bridge_dropped(d)
            argv = [
                sys.executable,
                "-c",
                "import sys; from tribots.benchmarks.link import stranger_flood; "
                "stranger_flood(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]))",
                bridge.endpoint,
                str(seconds),
                str(rate),
            ]
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
            lines: list[str] = []
            started = threading.Event()

            def read() -> None:
                assert proc.stdout is not None
                for line in proc.stdout:
                    lines.append(line.strip())
                    started.set()
                started.set()

            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            try:
                _answer(d, started.is_set, 60.0)  # the session goes on while it starts
                if lines[:1] != ["flooding"]:
                    raise RuntimeError(f"the stranger did not start: {lines}")
                flood, trips_f, skip_f = _phase(d, told, seconds)
                _answer(d, lambda: proc.poll() is not None, seconds + 30.0)
            finally:
                if proc.poll() is None:
                    proc.kill()
                proc.wait(10)
                reader.join(5)
            stranger = json.loads(lines[-1])
            dropped1 = _bridge_dropped(d)
            quiet_b, trips_b, skip_b = _phase(d, told, seconds / 2)
    quiet = np.concatenate([quiet_a, quiet_b])
    q99, f99 = float(np.percentile(quiet, 99)), float(np.percentile(flood, 99))
    ratio = f99 / q99 if q99 > 0 else float("nan")
    trips = trips_f
    return {
        "interval_p99_ratio": ratio,
        "interval_ms_p50": float(np.percentile(flood, 50)),
        "interval_ms_p99": f99,
        "interval_ms_max": float(flood.max()),
        "watchdog_trips": trips,
        "frames_skipped": skip_f,
        "quiet_interval_ms_p50": float(np.percentile(quiet, 50)),
        "quiet_interval_ms_p99": q99,
        "quiet_interval_ms_max": float(quiet.max()),
        "quiet_watchdog_trips": trips_a + trips_b,
        "quiet_frames_skipped": skip_a + skip_b,
        "stranger_target_per_s": rate,
        "stranger_offered_per_s": stranger["sent"] / stranger["seconds"],
        "stranger_refused_by_its_queue": stranger["refused"],
        "stranger_cpu_s": stranger["cpu_s"],
        "stranger_message_bytes": stranger["bytes"],
        "bridge_dropped": dropped1 - dropped0,
        "bridge_dropped_per_s": (dropped1 - dropped0) / stranger["seconds"],
        "bridge_dropped_share": (dropped1 - dropped0) / max(1, stranger["sent"]),
        "frames": len(flood) + 1,
        "quiet_frames": len(quiet) + 2,
        "seconds": seconds,
        "targets_met": {
            "interval_p99": bool(ratio <= FLOOD_TARGETS["interval_p99_ratio_max"]),
            "watchdog": trips <= FLOOD_TARGETS["watchdog_trips_max"],
        },
        "measures": "frame -> next frame at the controller, answering each (realtime, 40 ms)",
    }
