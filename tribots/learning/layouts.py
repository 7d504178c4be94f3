"""Knot layouts of the Q-function map: the paper's even spacing, and one dense at contact.

The paper's even lattice puts the whole final approach (gap to the face 0-0.3 m, relative
speed within the 0.6 m/s tolerance) in about one cell, so the greedy policy cannot tell a
soft touch from a bump. :func:`contact_map` keeps the working area and the state, and moves
knots to where that decision is made: the ball just in front of the face, |y| small, the
robot's velocity across the ball's path small, the ball slow.
"""

from dataclasses import dataclass

import numpy as np

from sim.presets import Preset
from tribots.learning.train import MapSpec, paper_map

FACE_X = -0.26
"""Ball x (ball frame, relative to the robot centre) at a front touch: face 0.15 + ball 0.11."""


@dataclass(frozen=True)
class Focus:
    """Where one dimension's knots crowd: a peak of knot density at ``centre``.

    The density is ``1 + gain * exp(-((x - centre) / width)^2)``; the knots are its quantiles,
    so ``gain`` 0 gives the even spacing and a larger one packs more knots near ``centre``.
    """

    centre: float
    width: float
    gain: float


def focused_knots(lo: float, hi: float, n: int, focus: Focus) -> np.ndarray:
    """``n`` knots from ``lo`` to ``hi`` (both included) spaced by the density of ``focus``."""
    fine = np.linspace(lo, hi, 4001)
    density = 1.0 + focus.gain * np.exp(-(((fine - focus.centre) / focus.width) ** 2))
    cdf = np.concatenate(([0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(fine))))
    knots = np.interp(np.linspace(0.0, cdf[-1], n), cdf, fine)
    knots[0], knots[-1] = lo, hi
    return knots


def focused_map(preset: Preset, kind: str, sizes: tuple[int, ...], focus: tuple[Focus, ...]):
    """A map over the paper's box with ``sizes[d]`` knots per dimension crowded by ``focus``."""
    box = paper_map(preset, kind)
    n_knots = [s + (1 if kind == "grid" else 0) for s in sizes]
    knots = tuple(
        tuple(float(v) for v in focused_knots(lo, hi, n, f))
        for lo, hi, n, f in zip(box.lo, box.hi, n_knots, focus, strict=True)
    )
    return MapSpec(kind, box.lo, box.hi, tuple(sizes), True, knots)


CONTACT_FOCUS: tuple[Focus, ...] = (
    Focus(FACE_X - 0.19, 0.6, 5.0),
    Focus(0.0, 0.4, 4.0),
    Focus(0.0, 1.5, 0.0),
    Focus(0.0, 0.5, 3.0),
    Focus(0.0, 1.5, 1.0),
)
"""The crowding of :func:`contact_map` over (ball x, y, robot vx, robot vy, ball speed), in
metres and m/s, chosen on ``lattice`` by 10 M-step tries: crowding much harder (or also in
vx, or more knots in ball speed) scored worse, as the far region then goes untrained."""


def contact_map(preset: Preset, kind: str = "lattice") -> MapSpec:
    """The paper's number of knots, crowded where the intercept is won or lost."""
    sizes = paper_map(preset, kind).sizes
    return focused_map(preset, kind, sizes, CONTACT_FOCUS)


MAPS = {"paper": paper_map, "contact": contact_map}
CONTACT_TRAINING: dict = {"restart": 0.3}
"""How the contact map is trained beyond the paper: part of the trajectories restart from
states visited near the ball, where the intercept is decided (``train`` keywords)."""


def map_spec(preset: Preset, kind: str, layout: str = "paper", mirror: bool = True) -> MapSpec:
    """The map of ``kind`` (grid or lattice) with its knots laid out by ``layout``."""
    if layout not in MAPS:
        raise ValueError(f"unknown map layout {layout!r}; use {' or '.join(MAPS)}")
    if layout == "paper":
        return paper_map(preset, kind, mirror)
    if not mirror:
        raise ValueError(f"the {layout} layout covers y >= 0 only: it needs the mirror symmetry")
    return MAPS[layout](preset, kind)
