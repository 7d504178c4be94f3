"""``tribots log info``: what a link log holds, at a glance (as ``ros2 bag info`` does).

Everything is read from the records themselves (:func:`drivers.record.read_log`); times are
seconds since the log's first timed record, on the controller's monotonic clock.
"""

import math
import os
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

from drivers.record import Log, LogError, read_log
from tribots.logs.decision import switches

__all__ = ["GAP_S", "LogInfo", "load_log", "log_info"]

GAP_S = 0.1
"""A pause between two frames received longer than this is a gap (2.5 cycles of 40 ms)."""


def load_log(path: str | os.PathLike) -> Log:
    """The log at ``path``; a file that is not one raises :class:`LogError` naming the file and
    why (an OSError becomes one too), so that every ``tribots log`` command says it alike."""
    try:
        return read_log(path)
    except IsADirectoryError:
        raise LogError(f"{path}: not a tribots log (a folder)") from None
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as e:
        raise LogError(f"{path}: cannot read it ({e.strerror or e})") from None
    except LogError as e:
        why = str(e).split(" (", 1)[1].rstrip(")") if " (" in str(e) else str(e)
        raise LogError(f"{path}: not a tribots log ({why})") from None


@dataclass
class LogInfo:
    path: str
    records: int
    kinds: dict[str, int]
    """Records of each kind (``frame``, ``cmd``, ``event``, ``decision`` ...)."""
    duration_s: float
    t_wall: float | None
    """Unix time the log was opened (its header)."""
    frames: int
    frames_skipped: int
    """Frames superseded by a newer one in the same cycle (never seen by the controller)."""
    commands: int
    stale_brakes: int
    """Commands that answer no frame (sent while the link was stale)."""
    frames_missing: int
    """Frame numbers never received (gaps in ``seq`` within a session): dropped on the way."""
    gaps: int
    """Pauses of more than :data:`GAP_S` between frames received."""
    largest_gap_s: float
    largest_gap_at_s: float
    """When the largest gap began."""
    gap_times_s: list[tuple[float, float]]
    """(start, length) of the first gaps, in time order."""
    stale_events: int
    """Times the link went stale (``link lost`` until it is fresh again)."""
    reconnects: int
    """Welcomes after the first: the controller connected again."""
    early_dropped: int
    protocol: int | None
    controller: str
    tree: str
    robot_side: dict[str, Any]
    episodes: dict[str, int] = field(default_factory=dict)
    """Episodes by outcome (sim-only ``episode`` fields of the frames)."""
    decisions: int = 0
    switches: int = 0
    torn_bytes: int = 0
    problem: str = ""

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["gap_times_s"] = [list(g) for g in self.gap_times_s]
        return d

    def lines(self) -> list[str]:
        """The summary a user reads."""
        k = self.kinds
        out = [
            f"log        {self.path}",
            f"duration   {self.duration_s:.2f} s, {self.records} records "
            + "("
            + ", ".join(f"{n} {kind}" for kind, n in sorted(k.items()))
            + ")",
            f"controller {self.controller or '(not named)'}",
            f"tree       {self.tree or '(not named)'}",
        ]
        rs = self.robot_side
        if rs:
            side = f"{rs.get('name', '?')} ({rs.get('kind', '?')}, {rs.get('mode', '?')})"
            if rs.get("preset"):
                side += f", preset {rs['preset']}"
            out.append(f"robot side {side}, protocol {self.protocol}")
        out.append(
            f"frames     {self.frames} handed to the controller, {self.frames_skipped} superseded, "
            f"{self.frames_missing} missing (dropped)"
        )
        out.append(
            f"commands   {self.commands}"
            + (f" ({self.stale_brakes} stale-link brakes)" if self.stale_brakes else "")
        )
        if self.gaps:
            first = ", ".join(f"{s:.2f} s ({g * 1e3:.0f} ms)" for s, g in self.gap_times_s[:5])
            out.append(
                f"gaps       {self.gaps} over {GAP_S * 1e3:.0f} ms; largest "
                f"{self.largest_gap_s * 1e3:.0f} ms at {self.largest_gap_at_s:.2f} s; "
                f"first: {first}"
            )
        else:
            out.append(f"gaps       none over {GAP_S * 1e3:.0f} ms")
        out.append(
            f"link       {self.stale_events} lost (stale), {self.reconnects} reconnects, "
            f"{self.early_dropped} early_dropped"
        )
        if self.episodes:
            total = sum(self.episodes.values())
            outs = ", ".join(f"{n} {o}" for o, n in sorted(self.episodes.items()))
            out.append(f"episodes   {total}: {outs}")
        if self.decisions:
            out.append(f"decisions  {self.decisions} cycles, {self.switches} switches")
        if self.problem:
            out.append(f"note       the log ends early: {self.problem}")
        return out


def _tree_of(meta: dict[str, Any]) -> str:
    if meta.get("description"):
        return str(meta["description"])
    args = meta.get("controller_args")
    if not isinstance(args, dict):
        return ""
    if args.get("policy"):
        return f"{args['policy']} alone"
    return str(args.get("tree") or "the default tree")


def log_info(path: str | os.PathLike, log: Log | None = None, max_gaps: int = 20) -> LogInfo:
    """The summary of the log at ``path`` (already read: ``log``)."""
    log = load_log(path) if log is None else log
    meta = log.header.get("meta") or {}
    kinds: Counter[str] = Counter()
    t0 = t1 = math.nan
    frames = cmds = stale_brakes = missing = stale = welcomes = early = 0
    gaps: list[tuple[float, float]] = []
    n_gaps = 0
    largest = (0.0, math.nan)
    last_frame_t = math.nan
    last_seq: int | None = None
    robot_side: dict[str, Any] = {}
    outcomes: dict[Any, str] = {}
    acted: set[Any] = set()  # episodes the controller sent a command in (not a stale brake)
    frame_episode: Any = None
    decisions = 0
    for rec in log.records:
        kind = str(rec.get("k"))
        kinds[kind] += 1
        t = rec.get("t")
        if isinstance(t, int | float) and math.isfinite(t):
            t0 = t if math.isnan(t0) else min(t0, t)
            t1 = t if math.isnan(t1) else max(t1, t)
        m = rec.get("m") if isinstance(rec.get("m"), dict) else {}
        if kind in ("frame", "frame_skipped"):
            seq = m.get("seq")
            if isinstance(seq, int):
                if last_seq is not None and seq > last_seq + 1:
                    missing += seq - last_seq - 1
                last_seq = seq
            ep = m.get("episode")
            if isinstance(ep, dict) and ep.get("outcome"):
                frame_episode = ep.get("id")
                outcomes[frame_episode] = str(ep["outcome"])
        if kind == "frame":
            frames += 1
            if isinstance(t, int | float):
                if math.isfinite(last_frame_t) and t - last_frame_t > GAP_S:
                    n_gaps += 1
                    g = (last_frame_t - t0, t - last_frame_t)
                    if len(gaps) < max_gaps:
                        gaps.append(g)
                    if g[1] > largest[0]:
                        largest = (g[1], g[0])
                last_frame_t = t
        elif kind == "cmd":
            cmds += 1
            frame_seq = m.get("frame_seq")
            if not isinstance(frame_seq, int) or frame_seq < 0:
                stale_brakes += 1
            elif frame_episode is not None:
                acted.add(frame_episode)
        elif kind == "welcome":
            welcomes += 1
            last_seq = None  # a new session numbers its frames again
            sim = m.get("sim") if isinstance(m.get("sim"), dict) else {}
            robot_side = {
                "name": m.get("name"),
                "kind": m.get("kind"),
                "mode": m.get("mode"),
                "preset": sim.get("preset"),
            }
        elif kind == "event":
            if m.get("event") == "stale":
                stale += 1
            elif m.get("event") == "early_dropped":
                early += int(m.get("n", 0) or 0)
        elif kind == "decision":
            decisions += 1
    dur = 0.0 if math.isnan(t0) else t1 - t0
    # a running episode counts as unfinished only if the controller acted in it: the simulator
    # shows an idle episode before the controller's first reset, which no one ran
    episodes = Counter(
        "unfinished" if o == "running" else o
        for e, o in outcomes.items()
        if o != "running" or e in acted
    )
    return LogInfo(
        path=str(path),
        records=len(log.records) + 1,
        kinds=dict(kinds),
        duration_s=dur,
        t_wall=log.header.get("t_wall"),
        frames=frames,
        frames_skipped=kinds["frame_skipped"],
        commands=cmds,
        stale_brakes=stale_brakes,
        frames_missing=missing,
        gaps=n_gaps,
        largest_gap_s=largest[0],
        largest_gap_at_s=largest[1] if n_gaps else 0.0,
        gap_times_s=gaps,
        stale_events=stale,
        reconnects=max(0, welcomes - 1),
        early_dropped=early,
        protocol=log.header.get("protocol"),
        controller=str(meta.get("controller") or ""),
        tree=_tree_of(meta),
        robot_side=robot_side,
        episodes=dict(episodes),
        decisions=decisions,
        switches=len(switches(log.records)) if decisions else 0,
        torn_bytes=log.torn_bytes,
        problem=log.problem,
    )
