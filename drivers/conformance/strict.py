"""Checks of what a robot side must refuse or do on its own, which the other checks could not
see (a bridge passed all of them while accepting old command seqs, having no size check of its
own, or letting a takeover keep the motors driving)."""

import time

from drivers import protocol as P
from drivers.conformance.client import RawLink, frame_where, is_msg
from drivers.conformance.session import Result, Session
from tribots.core.types import DriveCommand


def _dropped(link: RawLink, timeout: float) -> int | None:
    """The peer's count of dropped messages, from the pong to a fresh ping."""
    seq = link.ping()
    got = link.wait(is_msg(P.Pong, seq=seq), timeout, since=link.mark())
    return got[1].dropped if got is not None else None  # type: ignore[union-attr]


def old_seq(s: Session) -> Result:
    """A command whose seq repeats the last or goes back is dropped (counted), carries
    nothing out and does not count as a command."""
    link = s.link
    link.wait(is_msg(P.Frame), s.timeout)
    last = link.command(DriveCommand(0.0, 0.0))
    got = link.wait(frame_where(lambda f: f.cmd_seq == last), s.timeout, since=link.mark())
    before = _dropped(link, s.timeout)
    if got is None or before is None:
        return False, "no frame echoing a command, or no pong"
    fs = link.last_frame.sensor.seq if link.last_frame else -1
    mark = link.mark()
    for seq in (last, last - 1):  # a repeat, then an older one
        link.send(P.Command(seq, DriveCommand(1.0, 0.0), fs, time.monotonic()))
    after = _dropped(link, s.timeout)
    link.pump(2 * s.w.cycle_s)
    echoed = [m.cmd_seq for _, m in link.log[mark:] if isinstance(m, P.Frame)]
    ok = after is not None and after - before == 2 and all(e == last for e in echoed)
    return ok, (
        f"a repeated and an older command seq were dropped (dropped {before} -> {after}) and "
        "not carried out"
        if ok
        else f"old command seqs: dropped {before} -> {after}, frames echo {sorted(set(echoed))}"
    )


def _padded_ping(link: RawLink, size: int) -> tuple[int, bytes]:
    """A ping of exactly ``size`` bytes (unknown keys are ignored by the protocol)."""
    link.ping_seq += 1
    d = P.to_wire(P.Ping(link.ping_seq, time.monotonic()), link.version)
    for i in range(15):
        d[f"pad{i:02d}"] = "x" * 250
    d["pad99"] = ""
    d["pad99"] = "x" * (size - len(P.pack(d)) - 1)  # a str of 32-255 has a 2-byte header
    data = P.pack(d)
    assert len(data) == size
    return link.ping_seq, data


def size_limit(s: Session) -> Result:
    """A message of exactly ``max_bytes`` is taken, one byte more is dropped by the peer's own
    size check (with nothing else wrong with it, no other limit can catch it)."""
    link = s.link
    limit = s.w.max_bytes
    seq_ok, data_ok = _padded_ping(link, limit)
    link.raw(data_ok)
    ok_pong = link.wait(is_msg(P.Pong, seq=seq_ok), s.timeout, since=link.mark())
    before = _dropped(link, s.timeout)
    seq_big, data_big = _padded_ping(link, limit + 1)
    link.raw(data_big)
    big_pong = link.wait(is_msg(P.Pong, seq=seq_big), 3 * s.w.cycle_s, since=link.mark())
    after = _dropped(link, s.timeout)
    ok = (
        ok_pong is not None
        and big_pong is None
        and before is not None
        and after is not None
        and after == before + 1
    )
    return ok, (
        f"a {limit}-byte message is answered, a {limit + 1}-byte one is dropped and counted"
        if ok
        else f"{limit} bytes answered: {ok_pong is not None}; {limit + 1} bytes answered: "
        f"{big_pong is not None}; dropped {before} -> {after}"
    )


def takeover(s: Session) -> Result:
    """A second controller takes over while the motors run: they stop, the new controller's
    frames say so until it commands, the old one is told ``replaced``. The new controller is
    the one the next checks use."""
    link = s.link
    mark = link.mark()
    link.command(DriveCommand(0.5, 0.0))
    running = link.wait(frame_where(lambda f: not f.sensor.motors_stopped), s.timeout, since=mark)
    if running is None:
        return False, "the motors did not run after a command (nothing to take over)"
    mark = link.mark()
    second = s.new_link()
    second.hello()
    welcome = second.wait(is_msg(P.Welcome), s.timeout)
    frame = second.wait(is_msg(P.Frame), s.timeout)
    old = link.wait(is_msg(P.Error, code="replaced"), s.timeout, since=mark)
    s.link = second
    stopped = frame is not None and frame[1].sensor.motors_stopped  # type: ignore[union-attr]
    ok = welcome is not None and stopped and old is not None
    return ok, (
        "a takeover while the motors ran: they stop, the new controller's frames say so, the "
        "old controller is told 'replaced'"
        if ok
        else f"takeover of running motors: new controller's first frame stopped: {stopped}; "
        f"'replaced' to the old one: {old is not None}"
    )
