"""``tribots log timeline LOG``: which behaviour was in control over time, as a picture.

Made from the log's ``decision`` records (``tribots/logs/decision.py``): one horizontal band
per behaviour, filled while it was in control; each switch is a numbered marker, and the
numbered list below the plot gives its reason from the decision trace. Episode starts (the
``reset`` records) are dashed lines. matplotlib (Agg) is imported only when drawing.
"""

import math
import os
from pathlib import Path

from drivers.record import Log
from tribots.logs.decision import Switch, switches

__all__ = ["MAX_LISTED", "NoDecisions", "Segment", "decision_times", "plot_timeline", "segments"]

MAX_LISTED = 40
"""Switches whose reason is written out under the plot (all are marked on it)."""


class NoDecisions(ValueError):
    """A log without decision records (written before they were recorded)."""


Segment = tuple[float, float, str]
"""(start, end, leaf): a stretch of time one leaf had control."""

CYCLE_S = 0.04


def decision_times(log: Log) -> list[float]:
    """The time of each decision record on the robot's clock (its frame's ``t``), episodes
    laid end to end (a simulator's clock starts again at each one), from 0; the record's own
    time where its frame is not in the log. In lockstep this is simulated time, not the
    controller's wall clock."""
    frame_t: dict[int, float] = {}
    out: list[float] = []
    offset = 0.0
    last = -math.inf
    t_first: float | None = None
    for r in log.records:
        k, m = r.get("k"), r.get("m")
        if not isinstance(m, dict):
            continue
        if k == "frame" and isinstance(m.get("seq"), int) and isinstance(m.get("t"), int | float):
            frame_t[m["seq"]] = float(m["t"])
        elif k == "decision":
            t = frame_t.get(m.get("frame_seq", -1))
            rt = r.get("t")
            if t is None:  # no frame: the record's own time, after the last one
                t = last + CYCLE_S if math.isfinite(last) else 0.0
                if isinstance(rt, int | float) and t_first is not None:
                    t = max(t, float(rt) - t_first)
            else:
                t += offset
                if t < last:  # a new episode: its clock starts again
                    offset += last - t + CYCLE_S
                    t = last + CYCLE_S
            if t_first is None and isinstance(rt, int | float):
                t_first = float(rt) - t
            out.append(t)
            last = t
    t0 = out[0] if out else 0.0
    return [t - t0 for t in out]


def segments(log: Log) -> tuple[list[Segment], list[Switch], list[float], list[float]]:
    """(segments, switches, episode starts, decision times) of the log
    (:func:`decision_times`)."""
    decs = [r for r in log.records if r.get("k") == "decision" and isinstance(r.get("m"), dict)]
    if not decs:
        raise NoDecisions(
            "no decision records (a log written before tribots recorded the behaviour in "
            "control; record it again with tribots run --record)"
        )
    xs = decision_times(log)
    sw = switches(log.records)
    segs: list[Segment] = []
    start = 0.0
    leaf: str | None = None
    for r, t in zip(decs, xs, strict=True):
        name = str(r["m"].get("leaf", ""))
        if name != leaf:
            if leaf is not None:
                segs.append((start, t, leaf))
            start, leaf = t, name
    if leaf is not None:
        segs.append((start, xs[-1] + CYCLE_S, leaf))  # the last decision holds for its cycle
    starts = []  # an episode starts at the first decision after a reset
    pending = False
    n = -1
    for r in log.records:
        if r.get("k") == "reset":
            pending = True
        elif r.get("k") == "decision" and isinstance(r.get("m"), dict):
            n += 1
            if pending:
                starts.append(xs[n])
                pending = False
    return segs, sw, starts, xs


def plot_timeline(log: Log, path: str | os.PathLike, title: str = "") -> tuple[Path, list[Switch]]:
    """Draw the timeline PNG at ``path``; the picture's path and the switches it marks."""
    from tribots.evaluation.plots import _plt, behaviour_colours

    segs, sw, resets, xs = segments(log)
    plt = _plt()
    names = list(dict.fromkeys(s[2] for s in segs))
    colours = behaviour_colours(names)
    row = {n: i for i, n in enumerate(names)}
    listed = sw[:MAX_LISTED]
    text_lines = [
        _cut(f"{i + 1}. {xs[s.decision]:.2f} s  {_switch_text(s)}") for i, s in enumerate(listed)
    ]
    if len(sw) > len(listed):
        text_lines.append(f"... and {len(sw) - len(listed)} more (tribots log timeline --json)")
    h_plot = 1.0 + 0.45 * len(names)
    h_text = 0.14 * len(text_lines) + 0.2
    fig, (ax, notes) = plt.subplots(
        2, 1, figsize=(11, h_plot + h_text), gridspec_kw={"height_ratios": [h_plot, h_text]}
    )
    for a, b, n in segs:
        ax.broken_barh([(a, max(b - a, 1e-3))], (row[n] - 0.35, 0.7), color=colours[n])
    for r in resets:
        ax.axvline(r, color="0.6", ls="--", lw=0.8)
    for i, s in enumerate(listed):
        x = xs[s.decision]
        y = row.get(s.leaf, 0)
        ax.plot([x], [y + 0.45], marker="v", color="k", ms=4)
        ax.annotate(str(i + 1), (x, y + 0.5), fontsize=7, ha="center", va="bottom")
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.7, len(names) - 0.1 + 0.3)
    end = max((s[1] for s in segs), default=1.0)
    ax.set_xlim(0, end if math.isfinite(end) and end > 0 else 1.0)
    ax.set_xlabel("time on the robot's clock (s), episodes end to end; dashed: an episode starts")
    ax.set_title(title or "behaviour in control", fontsize=10)
    notes.axis("off")
    notes.text(0, 1, "\n".join(text_lines), fontsize=7, va="top", family="monospace",
               transform=notes.transAxes)  # fmt: skip
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out, sw


def _cut(line: str, n: int = 160) -> str:
    return line if len(line) <= n else line[: n - 3] + "..."


def _switch_text(s: Switch) -> str:
    what = f"{s.previous or '-'} -> {s.leaf}" if s.event != "none" else f"{s.previous} -> stop"
    why = f"{s.node}: {s.event}, {s.reason}" if s.reason else s.event
    return f"{what}  ({why})"
