"""The pictures of ``tribots run``: trajectories coloured by the behaviour in control, and the
cycle timing (matplotlib, Agg backend, PNG files)."""

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

MAX_PANELS = 30
"""Episodes drawn at most (the first ones); the lab protocol's 30 fit."""

OUTCOME_MARK = {"intercept": "*", "contact": "x", "timeout": "s", "aborted": "s"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def behaviour_colours(names: Sequence[str]) -> dict[str, Any]:
    """A fixed colour per behaviour name, the same in every panel."""
    plt = _plt()
    cmap = plt.get_cmap("tab10")
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def plot_trajectories(
    episodes: Sequence[dict], tracks: Sequence[Any], path: Path, title: str, source: str
) -> Path:
    """One small panel per episode: the ball's path (grey), the robot's (dots coloured by the
    behaviour in control), the start (circles) and the outcome (a marker at the end).

    ``tracks[i]`` is an array of rows (robot x, y, ball x, y, behaviour index) and
    ``episodes[i]`` the episode's record (``label``, ``outcome``, ``time``); ``names`` maps
    behaviour indices to names through ``episodes[i]["_names"]``.
    """
    plt = _plt()
    n = min(len(episodes), MAX_PANELS)
    names: list[str] = []
    for e in episodes[:n]:
        for k in e["usage"]:
            if k not in names:
                names.append(k)
    colours = behaviour_colours(names)
    cols = min(6, max(1, n))
    rows = max(1, math.ceil(n / cols))
    width, height = 2.1 * cols, 2.1 * rows + 0.7
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for i in range(n):
        ax = axes.flat[i]
        e, tr = episodes[i], np.asarray(tracks[i], dtype=float)
        if tr.size:
            ax.plot(tr[:, 2], tr[:, 3], color="0.55", lw=1.0, ls="--")
            ax.plot(tr[0, 2], tr[0, 3], "o", color="0.45", ms=4, mfc="none")
            ax.plot(tr[0, 0], tr[0, 1], "o", color="k", ms=4, mfc="none")
            for j, name in enumerate(e["_names"]):
                m = tr[:, 4] == j
                if m.any():
                    ax.scatter(tr[m, 0], tr[m, 1], s=5, color=colours[name], lw=0)
            mark = OUTCOME_MARK.get(e["outcome"], "s")
            ax.plot(tr[-1, 0], tr[-1, 1], mark, color="k", ms=6, mfc="none")
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
        t = e.get("time")
        when = f" {t:.2f} s" if isinstance(t, float) and math.isfinite(t) else ""
        ax.set_title(f"{e['index'] + 1}: {e['label']}\n{e['outcome']}{when}", fontsize=7)
    handles = [
        plt.Line2D([], [], marker="o", ls="", color=colours[k], label=k, ms=5) for k in names
    ]
    handles.append(plt.Line2D([], [], color="0.55", ls="--", label="ball"))
    fig.legend(handles=handles, loc="lower center", ncol=min(8, len(handles)), fontsize=7,
               frameon=False)  # fmt: skip
    more = f" (first {n} of {len(episodes)})" if len(episodes) > n else ""
    fig.suptitle(f"{title}{more}\nrobot coloured by the behaviour in control ({source})",
                 fontsize=9)  # fmt: skip
    _fixed_layout(fig, width, height, rows, cols)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _fixed_layout(fig: Any, width: float, height: float, rows: int, cols: int) -> None:
    """Margins and gaps in inches, for the titles, tick labels and legend of these panels:
    ``tight_layout`` measured every tick label of every panel, most of the picture's time (9 of
    13 s for 20 panels on a loaded 2-core VM)."""
    top, bottom, left, right = 0.85, 0.55, 0.4, 0.1  # suptitle and titles; legend; ticks
    gap_h, gap_w = 0.6, 0.45  # a panel's two-line title above, ticks of the one below
    ax_h = (height - top - bottom - (rows - 1) * gap_h) / rows
    ax_w = (width - left - right - (cols - 1) * gap_w) / cols
    fig.subplots_adjust(
        left=left / width,
        right=1.0 - right / width,
        bottom=bottom / height,
        top=1.0 - top / height,
        hspace=gap_h / ax_h,
        wspace=gap_w / ax_w,
    )


def plot_timing(stats: Any, path: Path, title: str) -> Path:
    """Histograms of the compute time per cycle (by phase) and, in real time, of the period."""
    from tribots.runtime.cycle_stats import PHASES

    plt = _plt()
    realtime = not stats.lockstep and len(stats.period_error) > 0
    fig, axes = plt.subplots(1, 2 if realtime else 1, figsize=(9 if realtime else 5, 3.2),
                             squeeze=False)  # fmt: skip
    ax = axes[0, 0]
    total = np.asarray(stats.compute) * 1e3
    if total.size:
        # the range of the bulk; the rare long cycles (the machine busy elsewhere) pile up in
        # the last bin and are counted in the title
        hi = max(3.0 * float(np.percentile(total, 99)), 2.0)
        beyond = int((total > hi).sum())
        bins = np.linspace(0.0, hi, 50)
        ax.hist(np.clip(total, 0, hi), bins=bins, color="0.3", alpha=0.5, label="cycle total")
        for p in PHASES:
            if stats.lockstep and p == "receive":
                continue
            a = np.asarray(stats.phase[p]) * 1e3
            ax.hist(np.clip(a, 0, hi), bins=bins, histtype="step", lw=1.2, label=p)
        p99 = float(np.percentile(total, 99))
        ax.axvline(p99, color="k", ls=":", lw=1)
        more = f", {beyond} over {hi:.1f} ms (in the last bin)" if beyond else ""
        ax.set_title(f"compute per cycle: p99 {p99:.2f} ms{more}", fontsize=9)
    ax.set_xlabel("ms", fontsize=8)
    ax.set_ylabel("cycles", fontsize=8)
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    if realtime:
        ax = axes[0, 1]
        per = stats.period * 1e3 + np.asarray(stats.period_error) * 1e3
        ax.hist(per, bins=60, color="tab:blue")
        j99 = stats.jitter_ms_p99()
        ax.set_title(
            f"period (deadline {stats.period * 1e3:.0f} ms): jitter p99 {j99:.2f} ms, "
            f"{stats.overruns} overruns",
            fontsize=9,
        )
        ax.set_xlabel("ms between wake-ups", fontsize=8)
        ax.set_yscale("log")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
