"""A small link log written record by record, with known contents, for the ``tribots log``
tests (writing one with ``tribots run --record`` takes a minute)."""

from dataclasses import dataclass, field
from pathlib import Path

from drivers import protocol as P
from drivers.record import Recorder
from tribots.core.types import DriveCommand, SensorFrame

LEAVES = ("stop", "catch", "learned")


@dataclass
class Written:
    """What :func:`write_log` put into the log."""

    path: Path
    kinds: dict[str, int] = field(default_factory=dict)
    switches: list[tuple[int, str, str]] = field(default_factory=list)
    """(frame seq, leaf, reason) of each switch, in order."""
    gap_s: float = 0.3
    gap_at_s: float = 0.0
    missing: int = 1
    episodes: dict[str, int] = field(default_factory=dict)


def write_log(path: Path, frames_per_episode: int = 12, decisions: bool = True) -> Written:
    """Two episodes (intercept, timeout) of frames, commands and decisions; one pause of 0.3 s
    between frames, one frame number missing, a stale spell, a second welcome (reconnect)."""
    w = Written(Path(path))
    kinds: dict[str, int] = {}

    def put(rec: Recorder, kind: str, m: dict, t: float) -> None:
        rec.record(kind, m, t)
        kinds[kind] = kinds.get(kind, 0) + 1

    welcome = P.to_wire(P.Welcome(1, "fake-sim", "sim", "lockstep", capabilities=("reset",)))
    t = 100.0
    seq = cmd_seq = 0
    with Recorder(path, {"controller": "tribots.runtime.controller:controller_step",
                         "description": "the default tree (test)"}) as rec:  # fmt: skip
        put(rec, "welcome", welcome, t)
        put(rec, "event", {"event": "early_dropped", "n": 3}, t)
        for ep, outcome in enumerate(("intercept", "timeout")):
            put(rec, "reset", P.to_wire(P.Reset(ep + 1)), t)
            leaf = None
            for i in range(frames_per_episode):
                t += 0.04
                if ep == 0 and i == 5:
                    w.gap_at_s = t - 0.04 - 100.0  # the frame before the pause
                    t += w.gap_s - 0.04  # a pause of gap_s between two frames
                if ep == 1 and i == 3:
                    seq += 1  # a frame lost on the way
                last = i == frames_per_episode - 1
                info = P.EpisodeInfo(ep + 1, i, outcome if last else "running", 0.04 * i, ep + 1)
                sensor = SensorFrame(seq, 0.04 * i, (0.1 * i, 0.0, 0.0), (1.0, 0.0, 0.0),
                                     None if i == 2 else (2.0, 0.5))  # fmt: skip
                put(rec, "frame", P.to_wire(P.Frame(sensor, cmd_seq, episode=info)), t)
                new = LEAVES[0] if i < 2 else LEAVES[1 + ep]
                m = {"frame_seq": seq, "leaf": new, "event": "kept"}
                if new != leaf:
                    reason = f"first invocable (test {seq})"
                    m.update(event="started" if leaf is None else "switched", node="ball",
                             reason=reason, path=["ball", new])  # fmt: skip
                    w.switches.append((seq, new, reason))
                    leaf = new
                cmd_seq += 1
                c = P.Command(cmd_seq, DriveCommand(0.5, -0.25 * ep), seq, t)
                put(rec, "cmd", P.to_wire(c), t + 0.001)
                if decisions:
                    put(rec, "decision", m, t + 0.002)
                seq += 1
            w.episodes[outcome] = 1
        put(rec, "event", {"event": "stale"}, t + 0.1)
        cmd_seq += 1
        put(rec, "cmd", P.to_wire(P.Command(cmd_seq, DriveCommand.stop(), -1, t + 0.1)), t + 0.1)
        put(rec, "welcome", welcome, t + 0.2)
        put(rec, "event", {"event": "fresh"}, t + 0.2)
    w.kinds = kinds
    return w
