"""``tribots log timeline LOG``: which behaviour was in control over time, as a picture.

Made from the log's ``decision`` records (``tribots/logs/decision.py``): one horizontal band
per behaviour, filled while it was in control; each switch is a numbered marker, and the
numbered list below the plot gives its reason from the decision trace. Episode starts (the
``reset`` records) are dashed lines. matplotlib (Agg) is imported only when drawing.
"""

import math
import os
from pathlib import Path
from typing import Any

from drivers.record import Log
from tribots.logs.decision import Switch, switches

__all__ = ["MAX_LISTED", "NoDecisions", "Segment", "plot_timeline", "segments"]

MAX_LISTED = 40
"""Switches whose reason is written out under the plot (all are marked on it)."""


class NoDecisions(ValueError):
    """A log without decision records (written before they were recorded)."""


Segment = tuple[float, float, str]
"""(start, end, leaf): a stretch of time (s since the log's first decision) one leaf had."""


def segments(log: Log) -> tuple[list[Segment], list[Switch], list[float], float]:
    """(segments, switches, episode starts, t0) of the log; times relative to ``t0``, the
    first decision's time."""
    decs = [r for r in log.records if r.get("k") == "decision" and isinstance(r.get("m"), dict)]
    if not decs:
        raise NoDecisions(
            "no decision records (a log written before tribots recorded the behaviour in "
            "control; record it again with tribots run --record)"
        )
    t0 = float(decs[0]["t"])
    sw = switches(log.records)
    segs: list[Segment] = []
    start = prev_t = 0.0
    leaf: str | None = None
    for r in decs:
        t = float(r["t"]) - t0
        name = str(r["m"].get("leaf", ""))
        if name != leaf:
            if leaf is not None:
                segs.append((start, t, leaf))
            start, leaf = t, name
        prev_t = t
    if leaf is not None:
        segs.append((start, prev_t + 0.04, leaf))  # the last decision holds for its cycle
    resets = [
        float(r["t"]) - t0
        for r in log.records
        if r.get("k") == "reset" and isinstance(r.get("t"), int | float)
    ]
    return segs, sw, resets, t0


def plot_timeline(log: Log, path: str | os.PathLike, title: str = "") -> tuple[Path, list[Switch]]:
    """Draw the timeline PNG at ``path``; the picture's path and the switches it marks."""
    from tribots.evaluation.plots import _plt, behaviour_colours

    segs, sw, resets, t0 = segments(log)
    plt = _plt()
    names = list(dict.fromkeys(s[2] for s in segs))
    colours = behaviour_colours(names)
    row = {n: i for i, n in enumerate(names)}
    listed = sw[:MAX_LISTED]
    text_lines = [f"{i + 1}. {s.t - t0:.2f} s  {_switch_text(s)}" for i, s in enumerate(listed)]
    if len(sw) > len(listed):
        text_lines.append(f"... and {len(sw) - len(listed)} more (tribots log timeline --json)")
    h_plot = 1.0 + 0.45 * len(names)
    h_text = 0.17 * len(text_lines) + 0.3
    fig = plt.figure(figsize=(11, h_plot + h_text))
    ax = fig.add_axes((0.12, h_text / (h_plot + h_text) + 0.06 / (h_plot + h_text) * 4, 0.85,
                       (h_plot - 0.7) / (h_plot + h_text)))  # fmt: skip
    for a, b, n in segs:
        ax.broken_barh([(a, max(b - a, 1e-3))], (row[n] - 0.35, 0.7), color=colours[n])
    for r in resets:
        ax.axvline(r, color="0.6", ls="--", lw=0.8)
    for i, s in enumerate(listed):
        x = s.t - t0
        y = row.get(s.leaf, 0)
        ax.plot([x], [y + 0.45], marker="v", color="k", ms=4)
        ax.annotate(str(i + 1), (x, y + 0.5), fontsize=7, ha="center", va="bottom")
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.7, len(names) - 0.1 + 0.3)
    end = max((s[1] for s in segs), default=1.0)
    ax.set_xlim(0, end if math.isfinite(end) and end > 0 else 1.0)
    ax.set_xlabel("time since the first decision (s); dashed: an episode starts")
    ax.set_title(title or "behaviour in control", fontsize=10)
    fig.text(0.02, h_text / (h_plot + h_text) - 0.02, "\n".join(text_lines), fontsize=7,
             va="top", family="monospace")  # fmt: skip
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out, sw


def _switch_text(s: Switch) -> str:
    what = f"{s.previous or '-'} -> {s.leaf}" if s.event != "none" else f"{s.previous} -> stop"
    why = f"{s.node}: {s.event}, {s.reason}" if s.reason else s.event
    return f"{what}  ({why})"


def switch_dicts(sw: list[Switch]) -> list[dict[str, Any]]:
    return [s.__dict__ for s in sw]
