"""Drawing an episode as an RGB array, in the style of ``tribots run``'s trajectories.png
(matplotlib's Agg backend, imported only when drawing)."""

import math

import numpy as np

OUTCOME_MARK = {"intercept": "*", "contact": "x", "timeout": "s", "exit": "s"}
"""The outcome markers of ``tribots.evaluation.plots`` (exit: the ball left the area)."""


def draw_episode(track: np.ndarray, outcome: str, time: float, title: str) -> np.ndarray:
    """``track`` rows (robot x, y, ball x, y), one per step: the ball's path (grey, dashed),
    the robot's (dots), the starts (circles), the outcome (a marker) -> (H, W, 3) uint8."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.2, 3.2), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if track.size:
        ax.plot(track[:, 2], track[:, 3], color="0.55", lw=1.0, ls="--")
        ax.plot(track[0, 2], track[0, 3], "o", color="0.45", ms=4, mfc="none")
        ax.plot(track[0, 0], track[0, 1], "o", color="k", ms=4, mfc="none")
        ax.scatter(track[:, 0], track[:, 1], s=8, color="tab:blue", lw=0)
        if outcome != "running":
            mark = OUTCOME_MARK.get(outcome, "s")
            ax.plot(track[-1, 0], track[-1, 1], mark, color="k", ms=7, mfc="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=6)
    when = f" {time:.2f} s" if math.isfinite(time) else ""
    ax.set_title(f"{title}\n{outcome}{when}", fontsize=8)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
