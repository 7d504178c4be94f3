"""Linear function approximators for the Q-function: grid maps and lattice maps (paper §3.3).

Both are defined over a D-dimensional box by per-dimension sorted knots, stored padded as
``knots[D, K]`` with ``counts[D]`` knots used in each dimension. A state activates a few rows of
the weight table ``W[n_rows, n_actions]`` with feature weights; Q(x, a) is their weighted sum.

* Grid map: the cells between consecutive knots, one active row of weight 1 (a step function).
* Lattice map: the knots are vertices of a Kuhn triangulation; D + 1 active rows with
  barycentric weights (continuous, piecewise linear, exact on affine functions).

The njit kernels (:func:`features`, :func:`q_values`, :func:`kaczmarz_update`) work on plain
arrays and allocate nothing, so a Q-learning kernel can call them from its own njit loop;
:class:`FunctionMap` holds the arrays and checks them once. The kernels use numba's "numpy"
error model (no ZeroDivisionError checks): the checked knots never give a zero divisor.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

GRID = 0
"""Piecewise constant map over the cells between knots."""
LATTICE = 1
"""Piecewise linear map over the Kuhn triangulation of the knot lattice."""
MAX_DIM = 8
"""Largest supported dimension; ``idx_out``/``w_out`` need ``D + 1`` slots."""


@njit(cache=True, error_model="numpy")
def _search(knots: np.ndarray, d: int, lo: int, hi: int, x: float) -> int:
    """Largest j in [lo, hi] with knots[d, j] <= x, given knots[d, lo] <= x (binary search)."""
    while lo < hi:
        mid = (lo + hi + 1) >> 1
        if knots[d, mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True, error_model="numpy")
def features(
    kind: int,
    x: np.ndarray,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    idx_out: np.ndarray,
    w_out: np.ndarray,
) -> int:
    """Fill ``idx_out``/``w_out`` with the active rows of state ``x`` and their weights.

    Returns how many: 1 for ``GRID``, D + 1 for ``LATTICE`` (some weights may be 0). Both
    buffers need at least D + 1 entries (not checked: numba does no bounds checks). Inputs
    outside the box are clamped to it; NaN goes to the lower bound so indices stay valid. The
    cell of a coordinate on a knot is the one above it, except at the top knot.

    Speed notes (this is the innermost call of learning): the cell is guessed from uniform
    spacing and checked, so uniform knots search only when rounding puts a point on a knot
    into the cell below, and other knots fall back to binary search. The lattice fractions are
    sorted in ``w_out[1:]`` (their dimensions in ``idx_out[1:]``) by a branch-free
    compare-exchange network, as random fractions make a branchy sort mispredict; the simplex
    walk then overwrites both in place, so nothing is allocated. A single exit (and a search
    helper small enough for LLVM to inline) lets numba prune the reference counting of the
    array arguments, which would otherwise cost more than the work itself.
    """
    dim = counts.shape[0]
    base = 0
    for d in range(dim):
        n = counts[d]
        last = n - 2
        k0 = knots[d, 0]
        kn = knots[d, n - 1]
        v = x[d]
        v = kn if v > kn else v
        v = v if v >= k0 else k0  # also catches NaN
        i = min(int((v - k0) * (n - 1) / (kn - k0)), last)
        if v < knots[d, i]:  # np.int64(0), not a literal 0: one compiled _search, not two
            i = _search(knots, d, np.int64(0), i - 1, v)
        elif i < last and v >= knots[d, i + 1]:
            i = _search(knots, d, i + 1, last, v)
        base += i * strides[d]
        if kind == GRID:
            continue
        w_out[d + 1] = (v - knots[d, i]) / (knots[d, i + 1] - knots[d, i])
        idx_out[d + 1] = d
    if kind != GRID:
        # stable descending sort of (fraction, dimension) pairs: ties keep dimension order
        for p in range(dim - 1):
            for j in range(1, dim - p):
                a = w_out[j]
                b = w_out[j + 1]
                ia = idx_out[j]
                ib = idx_out[j + 1]
                s = b > a
                w_out[j] = b if s else a
                w_out[j + 1] = a if s else b
                idx_out[j] = ib if s else ia
                idx_out[j + 1] = ia if s else ib
    # simplex walk: v_k = v_{k-1} + e_pi(k-1); lambda_0 = 1 - f_pi(0),
    # lambda_k = f_pi(k-1) - f_pi(k), lambda_D = f_pi(D-1)
    idx_out[0] = base
    n_active = 1 if kind == GRID else dim + 1
    w_out[0] = 1.0 if kind == GRID else 1.0 - w_out[1]
    for k in range(1, n_active):
        idx_out[k] = idx_out[k - 1] + strides[idx_out[k]]
        if k < dim:
            w_out[k] = w_out[k] - w_out[k + 1]
    return n_active


@njit(cache=True, error_model="numpy")
def q_values(W: np.ndarray, idx: np.ndarray, w: np.ndarray, k: int, out: np.ndarray) -> None:
    """Write Q(x, a) = sum_j w[j] * W[idx[j], a] for every action into ``out``."""
    n_actions = W.shape[1]
    for a in range(n_actions):
        out[a] = 0.0
    for j in range(k):
        wj = w[j]
        row = idx[j]
        for a in range(n_actions):
            out[a] += wj * W[row, a]


@njit(cache=True, error_model="numpy")
def kaczmarz_update(
    W: np.ndarray,
    idx: np.ndarray,
    w: np.ndarray,
    k: int,
    action: int,
    target: float,
    alpha: float,
) -> float:
    """Kaczmarz step: move Q(x, action) the fraction ``alpha`` of the way to ``target``.

    W[idx_j, action] += alpha * (target - phi.w) * w_j / sum_j w_j^2; with alpha = 1 the value
    at x becomes the target. Returns the value before the update (for TD-error statistics).
    """
    value = 0.0
    norm = 0.0
    for j in range(k):
        value += w[j] * W[idx[j], action]
        norm += w[j] * w[j]
    step = alpha * (target - value) / norm
    for j in range(k):
        W[idx[j], action] += step * w[j]
    return value


@njit(cache=True, error_model="numpy")
def _values_batch(
    kind: int,
    X: np.ndarray,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    out: np.ndarray,
) -> None:
    """Q-values of every row of ``X`` into ``out[n, n_actions]``."""
    m = counts.shape[0] + 1
    idx = np.empty(m, dtype=np.int64)
    w = np.empty(m, dtype=np.float64)
    for r in range(X.shape[0]):
        k = features(kind, X[r], knots, counts, strides, idx, w)
        q_values(W, idx, w, k, out[r])


@njit(cache=True, error_model="numpy")
def _update_one(
    kind: int,
    x: np.ndarray,
    knots: np.ndarray,
    counts: np.ndarray,
    strides: np.ndarray,
    W: np.ndarray,
    action: int,
    target: float,
    alpha: float,
) -> float:
    """Features of ``x`` and a Kaczmarz update in one call (Python-side convenience)."""
    m = counts.shape[0] + 1
    idx = np.empty(m, dtype=np.int64)
    w = np.empty(m, dtype=np.float64)
    k = features(kind, x, knots, counts, strides, idx, w)
    return kaczmarz_update(W, idx, w, k, action, target, alpha)


def _row_strides(shape: Sequence[int]) -> np.ndarray:
    """Row-major strides (in rows) of a table with the given per-dimension sizes."""
    strides = np.ones(len(shape), dtype=np.int64)
    for d in range(len(shape) - 2, -1, -1):
        strides[d] = strides[d + 1] * shape[d + 1]
    return strides


def _pad_knots(knots_per_dim: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Check per-dimension knots and pack them into ``knots[D, K]`` and ``counts[D]``."""
    dim = len(knots_per_dim)
    if not 1 <= dim <= MAX_DIM:
        raise ValueError(f"need between 1 and {MAX_DIM} dimensions, got {dim}")
    arrays = []
    for d, kn in enumerate(knots_per_dim):
        a = np.asarray(kn, dtype=np.float64)
        if a.ndim != 1 or a.shape[0] < 2:
            raise ValueError(f"knots of dimension {d} must be 1-D with at least 2 entries")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"knots of dimension {d} must be finite")
        if not np.all(np.diff(a) > 0.0):
            raise ValueError(f"knots of dimension {d} must be strictly increasing")
        arrays.append(a)
    counts = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    knots = np.empty((dim, int(counts.max())), dtype=np.float64)
    for d, a in enumerate(arrays):
        knots[d, : a.shape[0]] = a
        knots[d, a.shape[0] :] = a[-1]  # padding is never read; keep it finite anyway
    return knots, counts


def _box(lo: Sequence[float], hi: Sequence[float], sizes: Sequence[int], least: int, what: str):
    """Check a box and per-dimension sizes given to the uniform constructors."""
    lo_a = np.asarray(lo, dtype=np.float64)
    hi_a = np.asarray(hi, dtype=np.float64)
    sizes_a = np.asarray(sizes)
    if lo_a.ndim != 1 or lo_a.shape != hi_a.shape or sizes_a.shape != lo_a.shape:
        raise ValueError(
            f"lo, hi and {what} must be 1-D of one length, got shapes "
            f"{lo_a.shape}, {hi_a.shape}, {sizes_a.shape}"
        )
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
        raise ValueError("lo and hi must be finite")
    if not np.all(lo_a < hi_a):
        raise ValueError("need lo < hi in every dimension")
    if sizes_a.dtype.kind not in "iu" or np.any(sizes_a < least):
        raise ValueError(f"{what} must be integers >= {least}, got {sizes_a.tolist()}")
    return lo_a, hi_a, [int(s) for s in sizes_a]


@dataclass(eq=False)
class FunctionMap:
    """A grid or lattice map with its weight table; see the module docstring.

    ``knots`` is the padded ``[D, K]`` array (``counts[d]`` used per dimension), ``strides``
    flatten the cell (grid) or vertex (lattice) multi-index row-major into rows of ``W``.
    """

    kind: int
    knots: np.ndarray
    counts: np.ndarray
    strides: np.ndarray
    W: np.ndarray
    n_actions: int

    def __post_init__(self) -> None:
        if self.kind not in (GRID, LATTICE):
            raise ValueError(f"kind must be GRID (0) or LATTICE (1), got {self.kind}")
        if self.knots.dtype != np.float64 or self.knots.ndim != 2:
            raise ValueError("knots must be a float64 array of shape (D, K)")
        if self.counts.dtype != np.int64 or self.counts.shape != (self.knots.shape[0],):
            raise ValueError("counts must be int64 of shape (D,)")
        if np.any(self.counts > self.knots.shape[1]):
            raise ValueError("counts must not exceed the padded knot width K")
        _pad_knots([self.knots[d, :c] for d, c in enumerate(self.counts)])
        sizes = self.counts - 1 if self.kind == GRID else self.counts
        if self.strides.dtype != np.int64 or not np.array_equal(self.strides, _row_strides(sizes)):
            raise ValueError("strides must be the int64 row-major strides of the table")
        n_rows = math.prod(int(s) for s in sizes)
        if self.n_actions < 1:
            raise ValueError(f"need at least one action, got {self.n_actions}")
        if (
            self.W.dtype != np.float64
            or self.W.shape != (n_rows, self.n_actions)
            or not self.W.flags.c_contiguous
        ):
            raise ValueError(
                f"W must be C-contiguous float64 of shape {(n_rows, self.n_actions)}, "
                f"got {self.W.dtype} {self.W.shape}"
            )

    @classmethod
    def from_knots(
        cls, kind: int, knots_per_dim: Sequence[np.ndarray], n_actions: int, init: float = 0.0
    ) -> "FunctionMap":
        """A map over the given per-dimension knots with every weight set to ``init``."""
        if kind not in (GRID, LATTICE):
            raise ValueError(f"kind must be GRID (0) or LATTICE (1), got {kind}")
        if int(n_actions) != n_actions or n_actions < 1:
            raise ValueError(f"n_actions must be a positive integer, got {n_actions}")
        knots, counts = _pad_knots(knots_per_dim)
        sizes = [int(c) - (1 if kind == GRID else 0) for c in counts]
        W = np.full((math.prod(sizes), int(n_actions)), float(init))
        return cls(kind, knots, counts, _row_strides(sizes), W, int(n_actions))

    @classmethod
    def grid(
        cls,
        lo: Sequence[float],
        hi: Sequence[float],
        cells: Sequence[int],
        n_actions: int,
        init: float = 0.0,
    ) -> "FunctionMap":
        """Grid map with ``cells[d]`` equal cells in dimension d (``cells[d] + 1`` knots)."""
        lo_a, hi_a, sizes = _box(lo, hi, cells, 1, "cells")
        knots = [np.linspace(a, b, n + 1) for a, b, n in zip(lo_a, hi_a, sizes, strict=True)]
        return cls.from_knots(GRID, knots, n_actions, init)

    @classmethod
    def lattice(
        cls,
        lo: Sequence[float],
        hi: Sequence[float],
        points: Sequence[int],
        n_actions: int,
        init: float = 0.0,
    ) -> "FunctionMap":
        """Lattice map with ``points[d]`` equally spaced vertices (>= 2) in dimension d."""
        lo_a, hi_a, sizes = _box(lo, hi, points, 2, "points")
        knots = [np.linspace(a, b, n) for a, b, n in zip(lo_a, hi_a, sizes, strict=True)]
        return cls.from_knots(LATTICE, knots, n_actions, init)

    @property
    def dim(self) -> int:
        return int(self.counts.shape[0])

    @property
    def n_rows(self) -> int:
        """Rows of ``W``: cells (grid) or vertices (lattice)."""
        return int(self.W.shape[0])

    @property
    def n_params(self) -> int:
        """Trainable parameters over all actions."""
        return int(self.W.size)

    @property
    def lo(self) -> np.ndarray:
        return self.knots[:, 0].copy()

    @property
    def hi(self) -> np.ndarray:
        return self.knots[np.arange(self.dim), self.counts - 1]

    def knots_list(self) -> list[np.ndarray]:
        """The used knots of each dimension."""
        return [self.knots[d, :c].copy() for d, c in enumerate(self.counts)]

    def nodes(self) -> np.ndarray:
        """Coordinates ``[n_rows, D]`` of each row: lattice vertices or grid cell centres.

        Lets training start transitions exactly at lattice vertices, as the paper does.
        """
        axes = self.knots_list()
        if self.kind == GRID:
            axes = [0.5 * (a[1:] + a[:-1]) for a in axes]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def _states(self, X: np.ndarray, ndim: int) -> np.ndarray:
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != ndim or X.shape[-1] != self.dim:
            want = "(D,)" if ndim == 1 else "(n, D)"
            raise ValueError(f"states must have shape {want} with D = {self.dim}, got {X.shape}")
        if np.isnan(X).any():
            raise ValueError("states must not contain NaN")
        return X

    def values(self, x: np.ndarray) -> np.ndarray:
        """Q(x, a) for every action, shape ``(n_actions,)``."""
        return self.values_batch(self._states(x, 1)[None, :])[0]

    def values_batch(self, X: np.ndarray) -> np.ndarray:
        """Q-values of each row of ``X[n, D]``, shape ``(n, n_actions)``."""
        X = self._states(X, 2)
        out = np.empty((X.shape[0], self.n_actions))
        _values_batch(self.kind, X, self.knots, self.counts, self.strides, self.W, out)
        return out

    def update(self, x: np.ndarray, action: int, target: float, alpha: float) -> float:
        """Kaczmarz update of Q(x, action) towards ``target``; returns the value before it."""
        x = self._states(x, 1)
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action must be in [0, {self.n_actions}), got {action}")
        if not (math.isfinite(target) and math.isfinite(alpha)):
            raise ValueError("target and alpha must be finite")
        return _update_one(
            self.kind,
            x,
            self.knots,
            self.counts,
            self.strides,
            self.W,
            int(action),
            float(target),
            float(alpha),
        )
