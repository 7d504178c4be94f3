"""The conformance kit: checks a robot-side peer against ``docs/protocol.md``.

:func:`run_conformance` connects to an endpoint as a controller and runs named checks in order:
the handshake, version negotiation, frames and their order and rate, commands and their echo,
heartbeats, the motor watchdog (stop within 100 ms, reported; resume on the next command),
bad input of every kind (each dropped and counted, none applied, the peer goes on), a message
beyond the transport limit, a flood of commands, resets (or their refusal), a second
controller taking over, and bye. Each check passes, fails or is skipped (with the reason).
Only the wire is looked at, so it checks a bridge written in any language.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zmq

from drivers import protocol as P
from drivers.security import ClientKeys, apply_client_keys, configure
from tribots.core.types import DriveCommand


@dataclass
class Check:
    name: str
    passed: bool | None
    """None: skipped (not applicable to this peer)."""
    detail: str
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "result": "skip" if self.passed is None else ("pass" if self.passed else "fail"),
            "detail": self.detail,
            "seconds": round(self.seconds, 3),
        }


class _Link:
    """A bare controller socket that logs everything it receives and answers pings."""

    def __init__(self, ctx: zmq.Context, endpoint: str, keys: ClientKeys | None) -> None:
        s = ctx.socket(zmq.DEALER)
        configure(s)
        s.setsockopt(zmq.SNDHWM, 1000)
        s.setsockopt(zmq.RCVHWM, 1000)
        if keys is not None:
            apply_client_keys(s, keys)
        s.connect(endpoint)
        self.sock = s
        self.version = P.PROTOCOL_VERSION
        self.log: list[tuple[float, P.Message]] = []
        self.bad: list[P.BadMessage] = []
        self.seq = 0
        self.ping_seq = 0
        self.last_frame: P.Frame | None = None
        self.cursor = 0
        self.sent_ok = True

    def close(self) -> None:
        self.sock.close(0)

    def raw(self, data: bytes | list[bytes]) -> bool:
        try:
            if isinstance(data, list):
                self.sock.send_multipart(data, flags=zmq.NOBLOCK)
            else:
                self.sock.send(data, flags=zmq.NOBLOCK)
            self.sent_ok = True
        except zmq.Again:
            self.sent_ok = False
        return self.sent_ok

    def send(self, msg: P.Message) -> bool:
        return self.raw(P.encode(msg, self.version))

    def hello(self, truth: bool = False) -> None:
        self.send(P.Hello(P.SUPPORTED_VERSIONS, "tribots-conformance", truth))

    def command(self, cmd: DriveCommand | None = None) -> int:
        self.seq += 1
        fs = self.last_frame.sensor.seq if self.last_frame else -1
        self.send(P.Command(self.seq, cmd or DriveCommand(0.0, 0.0), fs, time.monotonic()))
        return self.seq

    def ping(self) -> int:
        self.ping_seq += 1
        self.send(P.Ping(self.ping_seq, time.monotonic()))
        return self.ping_seq

    def pump(self, timeout: float) -> list[tuple[float, P.Message]]:
        """Everything that arrives within ``timeout`` (at least what is already there)."""
        out: list[tuple[float, P.Message]] = []
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if not self.sock.poll(max(0, int(left * 1000)) if left > 0 else 0):
                if left <= 0:
                    return out
                continue
            while True:
                try:
                    parts = self.sock.recv_multipart(flags=zmq.NOBLOCK)
                except zmq.Again:
                    break
                now = time.monotonic()
                try:
                    if len(parts) != 1:
                        raise P.BadMessage("multipart", f"{len(parts)} parts")
                    msg = P.decode(parts[0], accept=P.CONTROLLER_ACCEPTS, version=self.version)
                except P.BadMessage as e:
                    self.bad.append(e)
                    continue
                if isinstance(msg, P.Welcome):
                    self.version = msg.version
                if isinstance(msg, P.Ping):
                    self.send(P.Pong(msg.seq, msg.t, len(self.bad)))
                if isinstance(msg, P.Frame):
                    self.last_frame = msg
                self.log.append((now, msg))
                out.append((now, msg))
            if time.monotonic() >= end:
                return out

    def mark(self) -> int:
        """A position in the log: ``wait(..., since=mark)`` looks only at what came after."""
        return len(self.log)

    def wait(
        self, pred: Callable[[P.Message], bool], timeout: float, since: int | None = None
    ) -> tuple[float, P.Message] | None:
        """The first message from ``since`` (default: after the last match) that satisfies
        ``pred``, receiving for at most ``timeout``."""
        i = self.cursor if since is None else since
        end = time.monotonic() + timeout
        while True:
            while i < len(self.log):
                t, m = self.log[i]
                i += 1
                if pred(m):
                    self.cursor = i
                    return t, m
            if time.monotonic() >= end:
                return None
            self.pump(min(0.01, max(0.0, end - time.monotonic())))


def _is(kind: type, **fields: Any) -> Callable[[P.Message], bool]:
    def pred(m: P.Message) -> bool:
        return isinstance(m, kind) and all(getattr(m, k) == v for k, v in fields.items())

    return pred


def _frame_where(f: Callable[[P.Frame], bool]) -> Callable[[P.Message], bool]:
    return lambda m: isinstance(m, P.Frame) and f(m)


@dataclass
class _Run:
    checks: list[Check] = field(default_factory=list)

    def add(self, name: str, passed: bool | None, detail: str, t0: float) -> bool:
        self.checks.append(Check(name, passed, detail, time.monotonic() - t0))
        return bool(passed)


def _bad_inputs(link: _Link) -> list[tuple[str, bytes | list[bytes]]]:
    """Messages every peer must drop and count, with names; none may be applied."""
    base = link.seq + 1000

    def cmd(seq: int, **over: Any) -> dict:
        d = P.to_wire(P.Command(seq, DriveCommand(1.0, 0.0), -1, 1.0), link.version)
        d.update(over)
        return d

    good = P.encode(P.Command(base + 99, DriveCommand(1.0, 0.0), -1, 1.0), link.version)
    missing = cmd(base + 5)
    del missing["ay"]
    nested: Any = 0.0
    for _ in range(100):
        nested = [nested]
    return [
        ("garbage bytes", b"\x00\xff\xc1 not msgpack \xc1"),
        ("empty message", b""),
        ("truncated", good[:-5]),
        ("trailing bytes", good + b"\x00"),
        ("oversized (10 kB)", P.pack({**cmd(base + 11), "pad": [0] * 10_000})),
        ("not a map", P.pack([1, 2, 3])),
        ("non-string key", P.pack({1: 2})),
        ("NaN acceleration", P.pack(cmd(base + 1, ax=math.nan))),
        ("infinite acceleration", P.pack(cmd(base + 2, ay=math.inf))),
        ("string for a number", P.pack(cmd(base + 3, ax="fast"))),
        ("bool for a number", P.pack(cmd(base + 4, ax=True))),
        ("missing field", P.pack(missing)),
        ("out of range", P.pack(cmd(base + 6, ax=1e6))),
        ("old protocol version", P.pack(cmd(base + 7, v=0))),
        ("unknown protocol version", P.pack(cmd(base + 8, v=99))),
        ("unknown type", P.pack({"type": "teleport", "v": link.version, "x": 1.0})),
        ("seq beyond 2^63", P.pack(cmd(2**64 - 1))),
        ("deep nesting", P.pack(cmd(base + 9, face=nested))),
        ("two-part message", [P.pack(cmd(base + 10)), b"x"]),
    ]


def run_conformance(
    endpoint: str,
    keys: ClientKeys | None = None,
    *,
    timeout: float = 2.0,
    progress: Callable[[Check], None] | None = None,
) -> list[Check]:
    """Run every check against the robot-side peer at ``endpoint``; the results in order."""
    ctx = zmq.Context()
    run = _Run()
    links: list[_Link] = []

    def new_link() -> _Link:
        lk = _Link(ctx, endpoint, keys)
        links.append(lk)
        return lk

    orig_add = run.add

    def add(name: str, passed: bool | None, detail: str, t0: float) -> bool:
        r = orig_add(name, passed, detail, t0)
        if progress is not None:
            progress(run.checks[-1])
        return r

    run.add = add  # type: ignore[method-assign]
    try:
        _checks(run, new_link, timeout)
    finally:
        for lk in links:
            lk.close()
        ctx.term()
    return run.checks


def _checks(run: _Run, new_link: Callable[[], _Link], timeout: float) -> None:
    link = new_link()
    # ---- handshake
    t0 = time.monotonic()
    link.hello()
    got = link.wait(_is(P.Welcome), timeout)
    if got is None:
        run.add("handshake", False, f"no valid welcome within {timeout:g} s", t0)
        run.add("(remaining checks)", False, "not run: no session", t0)
        return
    w = got[1]
    assert isinstance(w, P.Welcome)
    ok = w.version in P.SUPPORTED_VERSIONS and w.watchdog_s <= P.WATCHDOG_S + 1e-9
    run.add(
        "handshake",
        ok,
        f"welcome from {w.name!r}: {w.kind}, {w.mode}, protocol {w.version}, cycle "
        f"{w.cycle_s * 1000:g} ms, watchdog {w.watchdog_s * 1000:g} ms, capabilities "
        f"{list(w.capabilities)}" + ("" if ok else " (watchdog must be <= 100 ms)"),
        t0,
    )
    lockstep = w.mode == "lockstep"
    t0 = time.monotonic()
    got = link.wait(_is(P.Frame), timeout)
    run.add(
        "first_frame",
        got is not None,
        "a frame right after the welcome" if got else "no frame after the welcome",
        t0,
    )

    # ---- version negotiation and hello-first, on sockets of their own
    t0 = time.monotonic()
    other = new_link()
    other.raw(P.pack({**P.to_wire(P.Hello((99, 100), "old-controller")), "v": 99}))
    got = other.wait(lambda m: isinstance(m, P.Error | P.Welcome), timeout)
    ok = got is not None and isinstance(got[1], P.Error) and got[1].code == "version"
    run.add(
        "version_negotiation",
        ok,
        "a hello offering only versions 99, 100 is answered with error 'version'"
        if ok
        else f"expected error 'version', got {got[1] if got else 'nothing'}",
        t0,
    )
    t0 = time.monotonic()
    stranger = new_link()
    stranger.seq = 10**6
    stranger_seq = stranger.command(DriveCommand(3.0, 0.0))
    got = stranger.wait(lambda m: isinstance(m, P.Error | P.Frame), timeout)
    ok = got is not None and isinstance(got[1], P.Error) and got[1].code == "hello_required"
    run.add(
        "hello_required",
        ok,
        "a command before hello is refused with error 'hello_required'"
        if ok
        else f"expected error 'hello_required', got {got[1] if got else 'nothing'}",
        t0,
    )

    # ---- frames and commands
    t0 = time.monotonic()
    frames: list[tuple[float, P.Frame]] = []
    if lockstep:
        one_each = True
        for _ in range(20):
            s = link.command()
            got = link.wait(_frame_where(lambda f, s=s: f.cmd_seq == s), timeout)
            if got is None:
                one_each = False
                break
            assert isinstance(got[1], P.Frame)
            frames.append((got[0], got[1]))
        mark = link.mark()
        link.pump(0.1)
        extra = [m for _, m in link.log[mark:] if isinstance(m, P.Frame)]
        ok = one_each and not extra
        run.add(
            "lockstep",
            ok,
            f"{len(frames)} commands, one frame each, each echoing its command's seq"
            if ok
            else f"after {len(frames)} commands: a frame missing, or {len(extra)} extra",
            t0,
        )
    else:
        end = time.monotonic() + 0.6
        i = link.mark()
        while time.monotonic() < end:
            link.pump(0.01)
            for t, m in link.log[i:]:
                if isinstance(m, P.Frame):
                    frames.append((t, m))
                    link.command()
            i = link.mark()
        dts = [b[0] - a[0] for a, b in zip(frames, frames[1:], strict=False)]
        med = sorted(dts)[len(dts) // 2] if dts else math.inf
        ok = len(frames) >= 8 and abs(med - w.cycle_s) <= 0.25 * w.cycle_s
        run.add(
            "frame_rate",
            ok,
            f"{len(frames)} frames in 0.6 s, median interval {med * 1000:.1f} ms "
            f"(cycle {w.cycle_s * 1000:g} ms)",
            t0,
        )
    seqs = [f.sensor.seq for _, f in frames]
    ts = [f.sensor.t for _, f in frames]
    ordered = all(b > a for a, b in zip(seqs, seqs[1:], strict=False)) and all(
        b >= a for a, b in zip(ts, ts[1:], strict=False)
    )
    run.add(
        "frame_order",
        bool(frames) and ordered and not link.bad,
        f"{len(frames)} frames, seq increasing, t non-decreasing; "
        f"{len(link.bad)} invalid messages from the peer"
        + (f" (first: {link.bad[0]})" if link.bad else ""),
        t0,
    )
    t0 = time.monotonic()
    last = link.command()
    got = link.wait(_frame_where(lambda f: f.cmd_seq == last), timeout)
    echoes = [f.cmd_seq for _, f in frames]
    monotone = all(b >= a for a, b in zip(echoes, echoes[1:], strict=False))
    ok = got is not None and monotone and not got[1].sensor.motors_stopped  # type: ignore[union-attr]
    run.add(
        "command_echo",
        ok,
        f"frames report the last command taken (cmd_seq {last}) and motors running"
        if ok
        else "frames do not echo the last command's seq, or the motors are still stopped",
        t0,
    )
    stranger.pump(0.0)
    echoed = [m for _, m in link.log if isinstance(m, P.Frame) and m.cmd_seq == stranger_seq]
    if echoed:
        for c in run.checks:
            if c.name == "hello_required":
                c.passed, c.detail = False, "the command sent before hello was carried out"

    # ---- heartbeat
    t0 = time.monotonic()
    pseq = link.ping()
    got = link.wait(_is(P.Pong, seq=pseq), 0.5, since=link.mark())
    run.add(
        "ping_pong",
        got is not None,
        f"pong to ping {pseq} in {(got[0] - t0) * 1000:.1f} ms" if got else "no pong in 0.5 s",
        t0,
    )

    # ---- watchdog: stop commanding
    t0 = time.monotonic()
    mark = link.mark()
    t_last = time.monotonic()
    link.command(DriveCommand(1.0, 0.0))
    got = link.wait(_is(P.Status, motors_stopped=True), w.watchdog_s + 0.5, since=mark)
    if got is None:
        run.add("watchdog", False, "no status 'motors stopped' within 0.6 s of silence", t0)
    else:
        st = got[1]
        assert isinstance(st, P.Status)
        delay = got[0] - t_last
        ok = st.reason == "watchdog" and w.watchdog_s - 0.005 <= delay <= w.watchdog_s + 0.15
        run.add(
            "watchdog",
            ok,
            f"motors stopped {delay * 1000:.0f} ms after the last command and reported "
            f"(reason {st.reason!r}; limit {w.watchdog_s * 1000:g} ms + 150 ms slack)",
            t0,
        )
    t1 = time.monotonic()
    link.pump(0.3)
    times = [t_last] + [t for t, _ in link.log[mark:]] + [time.monotonic()]
    gaps = sorted(b - a for a, b in zip(times, times[1:], strict=False))
    median, longest = gaps[len(gaps) // 2], gaps[-1]
    period = max(w.heartbeat_s, w.cycle_s)
    late = [m for t, m in link.log[mark:] if isinstance(m, P.Frame) and t > t1]
    # periodic (median gap about one period) and never silent for long (one late message
    # on a loaded machine is not a failure; silence beyond the link timeout twice over is)
    ok = median <= period + 0.02 and longest <= 2 * P.LINK_TIMEOUT_S + period
    ok = ok and all(f.sensor.motors_stopped for f in late)
    run.add(
        "idle_heartbeat",
        ok,
        f"while no commands came the peer still sent something every {median * 1000:.0f} ms "
        f"(median; longest gap {longest * 1000:.0f} ms); {len(late)} frames meanwhile, "
        f"{sum(f.sensor.motors_stopped for f in late)} flag motors_stopped",
        t0,
    )
    t0 = time.monotonic()
    mark = link.mark()
    last = link.command(DriveCommand(0.0, 0.0))
    got = link.wait(_is(P.Status, motors_stopped=False), timeout, since=mark)
    fr = link.wait(_frame_where(lambda f: f.cmd_seq == last), timeout, since=mark)
    ok = got is not None and fr is not None and not fr[1].sensor.motors_stopped  # type: ignore[union-attr]
    run.add(
        "watchdog_resume",
        ok,
        "the next valid command restarts the motors (status and frames say so)"
        if ok
        else "no status 'motors running', or no frame with motors running, after a command",
        t0,
    )

    # ---- bad input
    t0 = time.monotonic()
    pseq = link.ping()
    got = link.wait(_is(P.Pong, seq=pseq), timeout, since=link.mark())
    d0 = got[1].dropped if got else None  # type: ignore[union-attr]
    battery = _bad_inputs(link)
    bad_seqs = {link.seq + 1000 + k for k in range(100)} | {2**64 - 1}
    mark = link.mark()
    for _, data in battery:
        link.raw(data)
    pseq = link.ping()
    got = link.wait(_is(P.Pong, seq=pseq), timeout, since=mark)
    d1 = got[1].dropped if got else None  # type: ignore[union-attr]
    counted = d0 is not None and d1 is not None and d1 - d0 >= len(battery)
    run.add(
        "bad_input_counted",
        counted,
        f"{len(battery)} bad messages ({', '.join(n for n, _ in battery)}): the dropped count "
        f"in pongs went {d0} -> {d1}",
        t0,
    )
    t0 = time.monotonic()
    last = link.command(DriveCommand(0.5, 0.0))
    got = link.wait(_frame_where(lambda f: f.cmd_seq == last), timeout, since=mark)
    applied = [m.cmd_seq for _, m in link.log if isinstance(m, P.Frame) and m.cmd_seq in bad_seqs]
    ok = got is not None and not applied
    run.add(
        "bad_input_survival",
        ok,
        "the peer goes on: none of the bad commands was taken, the next valid one was"
        if ok
        else f"after bad input: valid command taken {got is not None}, bad ones taken {applied}",
        t0,
    )

    # ---- a message beyond the transport limit: the peer may cut that connection, not die
    t0 = time.monotonic()
    link.raw(b"\x00" * (P.TRANSPORT_MAX_BYTES + 1024))
    link.pump(0.2)
    fresh = new_link()
    fresh.hello()
    got = fresh.wait(_is(P.Welcome), timeout)
    run.add(
        "huge_message",
        got is not None,
        f"after a {P.TRANSPORT_MAX_BYTES + 1024}-byte message the peer still answers a hello"
        if got
        else "no welcome after a message beyond the transport limit",
        t0,
    )
    link = fresh
    link.wait(_is(P.Frame), timeout)

    # ---- flood of commands: the peer may drop what it cannot send, but must go on
    t0 = time.monotonic()
    mark = link.mark()
    for _ in range(300):
        link.command(DriveCommand(0.1, 0.0))
    quiet_end = time.monotonic() + 3 * timeout
    seen = -2
    while time.monotonic() < quiet_end:  # until the peer has taken what it will take
        link.pump(0.1)
        newest = max((m.cmd_seq for _, m in link.log[mark:] if isinstance(m, P.Frame)), default=-1)
        if newest == seen:
            break
        seen = newest
    last = link.command(DriveCommand(0.0, 0.0))
    got = link.wait(_frame_where(lambda f: f.cmd_seq == last), timeout, since=mark)
    pseq = link.ping()
    pong = link.wait(_is(P.Pong, seq=pseq), timeout, since=mark)
    ok = got is not None and pong is not None
    run.add(
        "command_flood",
        ok,
        f"300 commands at once, then one more: the peer took it and still answers "
        f"({time.monotonic() - t0:.2f} s)"
        if ok
        else "after a flood of commands the peer does not take the next one or answer pings",
        t0,
    )

    # ---- reset
    t0 = time.monotonic()
    mark = link.mark()
    link.send(P.Reset(1, case=P.CaseRef(seed=7, count=5, index=2)))
    if "reset" in w.capabilities:

        def new_episode(seq: int) -> Callable[[P.Message], bool]:
            return _frame_where(lambda f: f.episode is not None and f.episode.reset_seq == seq)

        got = link.wait(new_episode(1), timeout, since=mark)
        ok = got is not None and got[1].episode.cycle == 0  # type: ignore[union-attr]
        mark = link.mark()
        state = P.InitialState((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (2.0, 0.0, -1.0, 0.0))
        link.send(P.Reset(2, state=state))
        got2 = link.wait(new_episode(2), timeout, since=mark)
        ok = ok and got2 is not None and got2[1].episode.outcome == "running"  # type: ignore[union-attr]
        run.add(
            "reset",
            ok,
            "a reset to a test case, and one to a given state, are each answered by the new "
            "episode's first frame"
            if ok
            else "a reset was not answered by a first frame of the new episode",
            t0,
        )
    else:
        got = link.wait(_is(P.Error, code="unsupported"), timeout, since=mark)
        run.add(
            "reset",
            got is not None,
            "no reset capability; a reset is refused with error 'unsupported'"
            if got
            else "no reset capability, yet a reset got no error 'unsupported'",
            t0,
        )

    # ---- a second controller takes over
    t0 = time.monotonic()
    mark = link.mark()
    second = new_link()
    second.hello()
    got = second.wait(_is(P.Welcome), timeout)
    old = link.wait(_is(P.Error, code="replaced"), timeout, since=mark)
    ok = got is not None and old is not None
    run.add(
        "takeover",
        ok,
        "a new hello takes over; the old controller is told 'replaced'"
        if ok
        else f"welcome to the new controller: {got is not None}; 'replaced' to the old one: "
        f"{old is not None}",
        t0,
    )
    link = second

    # ---- bye: a fresh command right before it, so the watchdog has no reason to act first;
    # if it still did (the peer's host stalled past the watchdog limit between the two), the
    # motors were already stopped and bye has nothing to report: say hello again and retry
    t0 = time.monotonic()
    got = None
    attempts = 0
    for attempts in range(1, 4):
        if attempts > 1:
            mark = link.mark()
            link.hello()
            if link.wait(_is(P.Welcome), timeout, since=mark) is None:
                break
        link.wait(_is(P.Frame), timeout)
        mark = link.mark()
        link.command(DriveCommand(0.0, 0.0))
        link.wait(_is(P.Status, motors_stopped=False), timeout, since=mark)
        mark = link.mark()
        link.command(DriveCommand(0.0, 0.0))
        link.send(P.Bye())
        got = link.wait(_is(P.Status, motors_stopped=True), timeout, since=mark)
        if got is None or got[1].reason != "watchdog":  # type: ignore[union-attr]
            break
    ok = got is not None and got[1].reason == "bye"  # type: ignore[union-attr]
    tries = f" ({attempts} attempts: the watchdog acted first before)" if attempts > 1 else ""
    run.add(
        "bye",
        ok,
        f"bye stops the motors at once (status reason 'bye'){tries}"
        if ok
        else f"after bye: {got[1] if got else 'no status'}",
        t0,
    )


def summary(checks: list[Check]) -> dict[str, Any]:
    failed = [c.name for c in checks if c.passed is False]
    return {
        "passed": not failed,
        "checks": [c.as_dict() for c in checks],
        "n_pass": sum(c.passed is True for c in checks),
        "n_fail": len(failed),
        "n_skip": sum(c.passed is None for c in checks),
        "failed": failed,
    }
