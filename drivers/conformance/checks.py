"""The checks of the conformance kit, one function each, in the order they run (:data:`CHECKS`).

A check takes the :class:`~drivers.conformance.session.Session` and returns ``(passed,
detail)`` (``passed`` None: skipped), or None when it does not apply to this peer at all
(``lockstep`` on a real-time peer and ``frame_rate`` on a lockstep one). Checks run in order
on one session and some leave what the next one needs in it (the welcome, the frames seen, a
position in the log). The checks of bad input are in :mod:`drivers.conformance.bad_input`,
beside their battery.
"""

import math
import time
from collections.abc import Callable
from typing import Any

from drivers import protocol as P
from drivers.conformance.bad_input import bad_input_counted, bad_input_survival
from drivers.conformance.client import frame_where, is_msg
from drivers.conformance.session import Result, Session
from drivers.conformance.strict import old_seq, size_limit, takeover
from tribots.core.types import DriveCommand

# ----------------------------------------------------------------------------- session


def handshake(s: Session) -> Result:
    s.link = s.new_link()
    s.link.hello()
    got = s.link.wait(is_msg(P.Welcome), s.timeout)
    if got is None:
        return False, f"no valid welcome within {s.timeout:g} s"
    w = got[1]
    assert isinstance(w, P.Welcome)
    s.welcome = w
    ok = w.version in P.SUPPORTED_VERSIONS and w.watchdog_s <= P.WATCHDOG_S + 1e-9
    return ok, (
        f"welcome from {w.name!r}: {w.kind}, {w.mode}, protocol {w.version}, cycle "
        f"{w.cycle_s * 1000:g} ms, watchdog {w.watchdog_s * 1000:g} ms, capabilities "
        f"{list(w.capabilities)}" + ("" if ok else " (watchdog must be <= 100 ms)")
    )


def first_frame(s: Session) -> Result:
    got = s.link.wait(is_msg(P.Frame), s.timeout)
    found = got is not None
    return found, "a frame right after the welcome" if found else "no frame after the welcome"


def version_negotiation(s: Session) -> Result:
    other = s.new_link()
    other.raw(P.pack({**P.to_wire(P.Hello((99, 100), "old-controller")), "v": 99}))
    got = other.wait(lambda m: isinstance(m, P.Error | P.Welcome), s.timeout)
    ok = got is not None and isinstance(got[1], P.Error) and got[1].code == "version"
    return ok, (
        "a hello offering only versions 99, 100 is answered with error 'version'"
        if ok
        else f"expected error 'version', got {got[1] if got else 'nothing'}"
    )


def hello_required(s: Session) -> Result:
    stranger = s.stranger = s.new_link()
    stranger.seq = 10**6
    s.stranger_seq = stranger.command(DriveCommand(3.0, 0.0))
    got = stranger.wait(lambda m: isinstance(m, P.Error | P.Frame), s.timeout)
    ok = got is not None and isinstance(got[1], P.Error) and got[1].code == "hello_required"
    return ok, (
        "a command before hello is refused with error 'hello_required'"
        if ok
        else f"expected error 'hello_required', got {got[1] if got else 'nothing'}"
    )


# ----------------------------------------------------------------------------- frames, commands


def lockstep(s: Session) -> Result | None:
    if s.w.mode != "lockstep":
        return None
    link, frames = s.link, s.frames
    one_each = True
    for _ in range(20):
        seq = link.command()
        got = link.wait(frame_where(lambda f, seq=seq: f.cmd_seq == seq), s.timeout)
        if got is None:
            one_each = False
            break
        assert isinstance(got[1], P.Frame)
        frames.append((got[0], got[1]))
    mark = link.mark()
    link.pump(0.1)
    extra = [m for _, m in link.log[mark:] if isinstance(m, P.Frame)]
    ok = one_each and not extra
    return ok, (
        f"{len(frames)} commands, one frame each, each echoing its command's seq"
        if ok
        else f"after {len(frames)} commands: a frame missing, or {len(extra)} extra"
    )


def frame_rate(s: Session) -> Result | None:
    if s.w.mode == "lockstep":
        return None
    link, frames = s.link, s.frames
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
    ok = len(frames) >= 8 and abs(med - s.w.cycle_s) <= 0.25 * s.w.cycle_s
    return ok, (
        f"{len(frames)} frames in 0.6 s, median interval {med * 1000:.1f} ms "
        f"(cycle {s.w.cycle_s * 1000:g} ms)"
    )


def frame_order(s: Session) -> Result:
    frames, bad = s.frames, s.link.bad
    seqs = [f.sensor.seq for _, f in frames]
    ts = [f.sensor.t for _, f in frames]
    ordered = all(b > a for a, b in zip(seqs, seqs[1:], strict=False)) and all(
        b >= a for a, b in zip(ts, ts[1:], strict=False)
    )
    return bool(frames) and ordered and not bad, (
        f"{len(frames)} frames, seq increasing, t non-decreasing; "
        f"{len(bad)} invalid messages from the peer" + (f" (first: {bad[0]})" if bad else "")
    )


def command_echo(s: Session) -> Result:
    link = s.link
    last = link.command()
    got = link.wait(frame_where(lambda f: f.cmd_seq == last), s.timeout)
    echoes = [f.cmd_seq for _, f in s.frames]
    monotone = all(b >= a for a, b in zip(echoes, echoes[1:], strict=False))
    ok = got is not None and monotone and not got[1].sensor.motors_stopped  # type: ignore[union-attr]
    if s.stranger is not None:  # was the command sent before hello carried out after all?
        s.stranger.pump(0.0)
        taken = [m for _, m in link.log if isinstance(m, P.Frame) and m.cmd_seq == s.stranger_seq]
        if taken:
            s.amend("hello_required", False, "the command sent before hello was carried out")
    return ok, (
        f"frames report the last command taken (cmd_seq {last}) and motors running"
        if ok
        else "frames do not echo the last command's seq, or the motors are still stopped"
    )


def ping_pong(s: Session) -> Result:
    t0 = time.monotonic()
    pseq = s.link.ping()
    got = s.link.wait(is_msg(P.Pong, seq=pseq), 0.5, since=s.link.mark())
    return got is not None, (
        f"pong to ping {pseq} in {(got[0] - t0) * 1000:.1f} ms" if got else "no pong in 0.5 s"
    )


# ----------------------------------------------------------------------------- watchdog


def watchdog(s: Session) -> Result:
    link, w = s.link, s.w
    s.mark = mark = link.mark()
    s.t_last = time.monotonic()
    link.command(DriveCommand(1.0, 0.0))
    got = link.wait(is_msg(P.Status, motors_stopped=True), w.watchdog_s + 0.5, since=mark)
    if got is None:
        return False, "no status 'motors stopped' within 0.6 s of silence"
    st = got[1]
    assert isinstance(st, P.Status)
    delay = got[0] - s.t_last
    ok = st.reason == "watchdog" and w.watchdog_s - 0.005 <= delay <= w.watchdog_s + 0.15
    return ok, (
        f"motors stopped {delay * 1000:.0f} ms after the last command and reported "
        f"(reason {st.reason!r}; limit {w.watchdog_s * 1000:g} ms + 150 ms slack)"
    )


def idle_heartbeat(s: Session) -> Result:
    link, w, mark = s.link, s.w, s.mark
    t1 = time.monotonic()
    link.pump(0.3)
    times = [s.t_last] + [t for t, _ in link.log[mark:]] + [time.monotonic()]
    gaps = sorted(b - a for a, b in zip(times, times[1:], strict=False))
    median, longest = gaps[len(gaps) // 2], gaps[-1]
    period = max(w.heartbeat_s, w.cycle_s)
    late = [m for t, m in link.log[mark:] if isinstance(m, P.Frame) and t > t1]
    # periodic (median gap about one period) and never silent for long (one late message
    # on a loaded machine is not a failure; silence beyond the link timeout twice over is)
    ok = median <= period + 0.02 and longest <= 2 * P.LINK_TIMEOUT_S + period
    ok = ok and all(f.sensor.motors_stopped for f in late)
    return ok, (
        f"while no commands came the peer still sent something every {median * 1000:.0f} ms "
        f"(median; longest gap {longest * 1000:.0f} ms); {len(late)} frames meanwhile, "
        f"{sum(f.sensor.motors_stopped for f in late)} flag motors_stopped"
    )


def watchdog_resume(s: Session) -> Result:
    link = s.link
    mark = link.mark()
    last = link.command(DriveCommand(0.0, 0.0))
    got = link.wait(is_msg(P.Status, motors_stopped=False), s.timeout, since=mark)
    fr = link.wait(frame_where(lambda f: f.cmd_seq == last), s.timeout, since=mark)
    ok = got is not None and fr is not None and not fr[1].sensor.motors_stopped  # type: ignore[union-attr]
    return ok, (
        "the next valid command restarts the motors (status and frames say so)"
        if ok
        else "no status 'motors running', or no frame with motors running, after a command"
    )


def huge_message(s: Session) -> Result:
    """A message beyond the transport limit: the peer may cut that connection, not die."""
    s.link.raw(b"\x00" * (P.TRANSPORT_MAX_BYTES + 1024))
    s.link.pump(0.2)
    fresh = s.new_link()
    fresh.hello()
    got = fresh.wait(is_msg(P.Welcome), s.timeout)
    s.link = fresh
    fresh.wait(is_msg(P.Frame), s.timeout)
    return got is not None, (
        f"after a {P.TRANSPORT_MAX_BYTES + 1024}-byte message the peer still answers a hello"
        if got
        else "no welcome after a message beyond the transport limit"
    )


def command_flood(s: Session) -> Result:
    """The peer may drop what it cannot send, but must go on."""
    link = s.link
    t0 = time.monotonic()
    mark = link.mark()
    for _ in range(300):
        link.command(DriveCommand(0.1, 0.0))
    quiet_end = time.monotonic() + 3 * s.timeout
    seen = -2
    while time.monotonic() < quiet_end:  # until the peer has taken what it will take
        link.pump(0.1)
        newest = max((m.cmd_seq for _, m in link.log[mark:] if isinstance(m, P.Frame)), default=-1)
        if newest == seen:
            break
        seen = newest
    last = link.command(DriveCommand(0.0, 0.0))
    got = link.wait(frame_where(lambda f: f.cmd_seq == last), s.timeout, since=mark)
    pseq = link.ping()
    pong = link.wait(is_msg(P.Pong, seq=pseq), s.timeout, since=mark)
    ok = got is not None and pong is not None
    return ok, (
        f"300 commands at once, then one more: the peer took it and still answers "
        f"({time.monotonic() - t0:.2f} s)"
        if ok
        else "after a flood of commands the peer does not take the next one or answer pings"
    )


# ----------------------------------------------------------------------------- sessions


def reset(s: Session) -> Result:
    link = s.link
    mark = link.mark()
    link.send(P.Reset(1, case=P.CaseRef(seed=7, count=5, index=2)))
    if "reset" not in s.w.capabilities:
        got = link.wait(is_msg(P.Error, code="unsupported"), s.timeout, since=mark)
        return got is not None, (
            "no reset capability; a reset is refused with error 'unsupported'"
            if got
            else "no reset capability, yet a reset got no error 'unsupported'"
        )

    def new_episode(seq: int) -> Callable[[P.Message], bool]:
        return frame_where(lambda f: f.episode is not None and f.episode.reset_seq == seq)

    got = link.wait(new_episode(1), s.timeout, since=mark)
    ok = got is not None and got[1].episode.cycle == 0  # type: ignore[union-attr]
    mark = link.mark()
    state = P.InitialState((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (2.0, 0.0, -1.0, 0.0))
    link.send(P.Reset(2, state=state))
    got2 = link.wait(new_episode(2), s.timeout, since=mark)
    ok = ok and got2 is not None and got2[1].episode.outcome == "running"  # type: ignore[union-attr]
    return ok, (
        "a reset to a test case, and one to a given state, are each answered by the new "
        "episode's first frame"
        if ok
        else "a reset was not answered by a first frame of the new episode"
    )


def bye(s: Session) -> Result:
    """A fresh command right before bye, so the watchdog has no reason to act first; if it
    still did (the peer's host stalled past the watchdog limit between the two), the motors
    were already stopped and bye has nothing to report: say hello again and retry."""
    link, timeout = s.link, s.timeout
    got: Any = None
    attempts = 0
    for attempts in range(1, 4):
        if attempts > 1:
            mark = link.mark()
            link.hello()
            if link.wait(is_msg(P.Welcome), timeout, since=mark) is None:
                break
        link.wait(is_msg(P.Frame), timeout)
        mark = link.mark()
        link.command(DriveCommand(0.0, 0.0))
        link.wait(is_msg(P.Status, motors_stopped=False), timeout, since=mark)
        mark = link.mark()
        link.command(DriveCommand(0.0, 0.0))
        link.send(P.Bye())
        got = link.wait(is_msg(P.Status, motors_stopped=True), timeout, since=mark)
        if got is None or got[1].reason != "watchdog":
            break
    ok = got is not None and got[1].reason == "bye"
    tries = f" ({attempts} attempts: the watchdog acted first before)" if attempts > 1 else ""
    return ok, (
        f"bye stops the motors at once (status reason 'bye'){tries}"
        if ok
        else f"after bye: {got[1] if got else 'no status'}"
    )


CHECKS: tuple[tuple[str, Callable[[Session], Result | None]], ...] = (
    ("handshake", handshake),
    ("first_frame", first_frame),
    ("version_negotiation", version_negotiation),
    ("hello_required", hello_required),
    ("lockstep", lockstep),
    ("frame_rate", frame_rate),
    ("frame_order", frame_order),
    ("command_echo", command_echo),
    ("old_seq", old_seq),
    ("ping_pong", ping_pong),
    ("size_limit", size_limit),
    ("watchdog", watchdog),
    ("idle_heartbeat", idle_heartbeat),
    ("watchdog_resume", watchdog_resume),
    ("bad_input_counted", bad_input_counted),
    ("bad_input_survival", bad_input_survival),
    ("huge_message", huge_message),
    ("command_flood", command_flood),
    ("reset", reset),
    ("takeover", takeover),
    ("bye", bye),
)
"""Every check by name, in the order they run; the first, ``handshake``, opens the session."""
