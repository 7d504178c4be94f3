"""Grid and lattice maps: hand-computed features, affine exactness, continuity, Kaczmarz updates.

Expected values come from hand computation or closed forms (affine functions, vertex
coordinates from ``np.meshgrid``, cells from ``np.searchsorted``), never from the code under
test.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from tribots.core.approx import (
    GRID,
    LATTICE,
    FunctionMap,
    features,
    kaczmarz_update,
    q_values,
)


def feats(m: FunctionMap, x) -> tuple[np.ndarray, np.ndarray]:
    """Active rows and weights of ``x`` straight from the njit kernel."""
    idx = np.full(m.dim + 1, -1, dtype=np.int64)
    w = np.full(m.dim + 1, np.nan)
    k = features(m.kind, np.asarray(x, dtype=np.float64), m.knots, m.counts, m.strides, idx, w)
    return idx[:k].copy(), w[:k].copy()


def as_dict(idx: np.ndarray, w: np.ndarray) -> dict[int, float]:
    """Rows with non-zero weight (order-free comparison)."""
    return {int(i): float(v) for i, v in zip(idx, w, strict=True) if v != 0.0}


def vertex_coords(knots_per_dim) -> np.ndarray:
    """Coordinates of every lattice vertex in row-major order, independent of the module."""
    mesh = np.meshgrid(*knots_per_dim, indexing="ij")
    return np.stack([g.ravel() for g in mesh], axis=1)


def random_knots(rng: np.random.Generator, lo: float, hi: float, n: int) -> np.ndarray:
    """Strictly increasing knots from lo to hi with uneven spacing."""
    gaps = rng.uniform(0.2, 3.0, size=n - 1)
    return lo + (hi - lo) * np.r_[0.0, np.cumsum(gaps)] / gaps.sum()


# --- sizes of the paper's maps -------------------------------------------------------------


def test_paper_grid_size_and_strides():
    m = FunctionMap.grid([0, -1, -1, -1, -1], [1.5, 1, 1, 1, 1], [15, 15, 10, 10, 10], 8)
    assert m.n_rows == 225_000
    assert m.n_params == 1_800_000  # "1.8 million cells in total"
    assert m.strides.tolist() == [15_000, 1_000, 100, 10, 1]
    assert m.counts.tolist() == [16, 16, 11, 11, 11]
    np.testing.assert_array_equal(m.lo, [0, -1, -1, -1, -1])
    np.testing.assert_array_equal(m.hi, [1.5, 1, 1, 1, 1])


def test_paper_lattice_size_and_strides():
    m = FunctionMap.lattice([0, -1, -3, -3, 0], [5, 1, 3, 3, 3.5], [17, 11, 12, 12, 6], 8)
    assert m.n_rows == 161_568
    assert m.n_params == 1_292_544  # "1.3 million parameters for all actions"
    # 11*12*12*6 = 9504, 12*12*6 = 864, 12*6 = 72, 6
    assert m.strides.tolist() == [9504, 864, 72, 6, 1]
    assert m.W.shape == (161_568, 8)


# --- grid map --------------------------------------------------------------------------------


def test_grid_hand_2d():
    # 3 x 2 unit cells on [0, 3] x [0, 2]; row = 2 * ix + iy
    m = FunctionMap.grid([0, 0], [3, 2], [3, 2], 2)
    m.W[:, 0] = 10.0 * np.arange(6)
    m.W[:, 1] = -np.arange(6)
    cases = {
        (1.5, 0.3): 2,  # cell (1, 0)
        (1.0, 1.0): 3,  # on both boundaries: upper cells (1, 1)
        (0.0, 0.0): 0,
        (2.999, 0.999): 4,  # (2, 0)
        (3.0, 2.0): 5,  # top corner stays in the last cell (2, 1)
        (3.0, 0.5): 4,  # top edge in x only
        (-5.0, 9.0): 1,  # clamped to (0, 2): cell (0, 1)
    }
    for x, row in cases.items():
        idx, w = feats(m, x)
        assert idx.tolist() == [row] and w.tolist() == [1.0], x
        np.testing.assert_array_equal(m.values(np.array(x)), [10.0 * row, -row])


def test_grid_hand_nonuniform():
    # cells x: [0,1), [1,4]; y: [-1,0), [0,0.5), [0.5,2]; strides (3, 1)
    m = FunctionMap.from_knots(GRID, [[0, 1, 4], [-1, 0, 0.5, 2]], 1)
    assert m.strides.tolist() == [3, 1]
    cases = {(3.9, 0.5): 5, (0.5, -0.2): 0, (1.0, 1.9): 5, (0.99, 0.49): 1, (4.0, -1.0): 3}
    for x, row in cases.items():
        assert feats(m, x)[0].tolist() == [row], x


def test_grid_nodes_are_cell_centres():
    m = FunctionMap.from_knots(GRID, [[0, 1, 4], [-1, 0, 0.5, 2]], 1)
    nodes = m.nodes()
    assert nodes.shape == (6, 2)
    np.testing.assert_array_equal(nodes[5], [2.5, 1.25])
    np.testing.assert_array_equal(nodes[1], [0.5, 0.25])
    for r, x in enumerate(nodes):
        assert feats(m, x)[0].tolist() == [r]


@pytest.mark.parametrize("skewed", [False, True])
def test_cells_match_searchsorted(skewed):
    # Uniform knots take the guess path, geometric ones the search path; points include knots.
    rng = np.random.default_rng(3)
    kn = np.geomspace(1e-3, 1.0, 14) - 1e-3 if skewed else np.linspace(-2.0, 5.0, 14)
    m = FunctionMap.from_knots(GRID, [kn], 1)
    xs = np.r_[kn, rng.uniform(kn[0] - 1, kn[-1] + 1, 500), np.nextafter(kn, np.inf)]
    for x in xs:
        expect = min(max(np.searchsorted(kn, x, side="right") - 1, 0), len(kn) - 2)
        assert feats(m, [x])[0][0] == expect, x


# --- lattice map -----------------------------------------------------------------------------


def test_lattice_hand_2d():
    m = FunctionMap.lattice([0, 0], [1, 1], [2, 2], 1)  # rows: (0,0)=0 (0,1)=1 (1,0)=2 (1,1)=3
    assert as_dict(*feats(m, [0.7, 0.2])) == pytest.approx({0: 0.3, 2: 0.5, 3: 0.2})
    assert as_dict(*feats(m, [0.2, 0.7])) == pytest.approx({0: 0.3, 1: 0.5, 3: 0.2})


def test_lattice_hand_3d_nonuniform():
    # knots [0,2,3] x [0,1] x [10,20]; strides (4, 2, 1); x = (2.5, 0.25, 17.5)
    # cells (1, 0, 0), fractions (0.5, 0.25, 0.75) -> order dim 2, 0, 1
    # walk 4 -> 5 (+e2) -> 9 (+e0) -> 11 (+e1), weights 0.25 each
    m = FunctionMap.from_knots(LATTICE, [[0, 2, 3], [0, 1], [10, 20]], 1)
    assert m.strides.tolist() == [4, 2, 1]
    idx, w = feats(m, [2.5, 0.25, 17.5])
    assert idx.tolist() == [4, 5, 9, 11]
    np.testing.assert_allclose(w, [0.25, 0.25, 0.25, 0.25], rtol=0, atol=1e-15)


def test_lattice_nodes_hand():
    m = FunctionMap.from_knots(LATTICE, [[0, 2, 3], [0, 1]], 1)
    np.testing.assert_array_equal(m.nodes(), [[0, 0], [0, 1], [2, 0], [2, 1], [3, 0], [3, 1]])


@pytest.mark.parametrize("uniform", [True, False])
def test_lattice_reproduces_affine_functions(uniform):
    rng = np.random.default_rng(7 if uniform else 8)
    lo = np.array([0.0, -0.8, -2.5, -2.5, 0.0])
    hi = np.array([5.0, 0.8, 2.5, 2.5, 3.5])
    pts = [5, 3, 6, 4, 3]
    if uniform:
        m = FunctionMap.lattice(lo, hi, pts, 3)
        knots = [np.linspace(a, b, n) for a, b, n in zip(lo, hi, pts, strict=True)]
    else:
        knots = [random_knots(rng, a, b, n) for a, b, n in zip(lo, hi, pts, strict=True)]
        m = FunctionMap.from_knots(LATTICE, knots, 3)
    A = rng.normal(size=(5, 3))
    c = rng.normal(size=3)
    m.W[:] = c + vertex_coords(knots) @ A
    X = rng.uniform(lo, hi, size=(400, 5))
    np.testing.assert_allclose(m.values_batch(X), c + X @ A, rtol=0, atol=1e-12)
    # points on knot planes and with tied fractions too
    X[:50, 0] = knots[0][2]
    X[50:100, 3] = X[50:100, 2]
    np.testing.assert_allclose(m.values_batch(X), c + X @ A, rtol=0, atol=1e-12)


def test_paper_lattice_reproduces_affine_function():
    lo = np.array([0.0, -math.pi / 4, -2.5, -2.5, 0.0])
    hi = np.array([5.0, math.pi / 4, 2.5, 2.5, 3.5])
    pts = [17, 11, 12, 12, 6]
    m = FunctionMap.lattice(lo, hi, pts, 2)
    coef = np.array([[1.0, -2.0], [0.5, 3.0], [-1.0, 0.0], [2.0, 1.0], [0.25, -0.5]])
    knots = [np.linspace(a, b, n) for a, b, n in zip(lo, hi, pts, strict=True)]
    m.W[:] = 4.0 + vertex_coords(knots) @ coef
    X = np.random.default_rng(0).uniform(lo, hi, size=(300, 5))
    np.testing.assert_allclose(m.values_batch(X), 4.0 + X @ coef, rtol=0, atol=1e-12)


def test_lattice_in_eight_dimensions():
    rng = np.random.default_rng(21)
    knots = [random_knots(rng, -1.0, 1.0, n) for n in (3, 2, 3, 2, 2, 3, 2, 2)]
    m = FunctionMap.from_knots(LATTICE, knots, 1)
    assert m.n_rows == 3**3 * 2**5
    coef = rng.normal(size=8)
    m.W[:, 0] = 0.5 + vertex_coords(knots) @ coef
    X = rng.uniform(-1, 1, size=(200, 8))
    np.testing.assert_allclose(m.values_batch(X)[:, 0], 0.5 + X @ coef, rtol=0, atol=1e-12)
    idx, w = feats(m, X[0])
    assert len(idx) == 9 and len(set(idx.tolist())) == 9 and np.all(w >= 0)


def test_lattice_value_at_vertex_is_its_weight():
    rng = np.random.default_rng(2)
    knots = [random_knots(rng, -1, 2, 4), random_knots(rng, 0, 1, 3), random_knots(rng, 5, 9, 3)]
    m = FunctionMap.from_knots(LATTICE, knots, 2)
    m.W[:] = rng.normal(size=m.W.shape)
    np.testing.assert_array_equal(m.values_batch(vertex_coords(knots)), m.W)


def test_lattice_is_continuous_across_faces():
    rng = np.random.default_rng(5)
    knots = [random_knots(rng, 0, 3, 4), random_knots(rng, -1, 1, 5), random_knots(rng, 2, 4, 3)]
    m = FunctionMap.from_knots(LATTICE, knots, 1)
    m.W[:, 0] = rng.uniform(-1, 1, size=m.n_rows)
    h_min = min(np.diff(k).min() for k in knots)
    lip = 2.0 * np.abs(m.W).max() / h_min  # bound on |dQ/dx_d| inside any simplex
    eps = 1e-9
    lo, hi = m.lo, m.hi
    for _ in range(200):
        x = rng.uniform(lo, hi)
        # (a) two fractions swap order: move dim 1 onto dim 0's fraction within one cell
        i0 = np.searchsorted(knots[0], x[0], side="right") - 1
        i1 = np.searchsorted(knots[1], x[1], side="right") - 1
        f0 = (x[0] - knots[0][i0]) / (knots[0][i0 + 1] - knots[0][i0])
        f = min(max(f0, 2 * eps), 1 - 2 * eps)
        h1 = knots[1][i1 + 1] - knots[1][i1]
        a, b = x.copy(), x.copy()
        a[1] = knots[1][i1] + (f - eps) * h1
        b[1] = knots[1][i1] + (f + eps) * h1
        assert abs(m.values(a)[0] - m.values(b)[0]) <= lip * 2.5 * eps * h1
        # (b) a coordinate crosses a knot plane into the next cell
        d = rng.integers(3)
        kn = knots[d][rng.integers(1, len(knots[d]) - 1)]
        a, b = x.copy(), x.copy()
        a[d], b[d] = kn - eps, kn + eps
        assert abs(m.values(a)[0] - m.values(b)[0]) <= lip * 2.5 * eps
        # (c) any small step
        delta = rng.normal(size=3) * 1e-7
        assert abs(m.values(x + delta)[0] - m.values(x)[0]) <= lip * np.abs(delta).sum() * 1.01


def test_grid_is_a_step_function():
    # The same two-sided probe of the lattice test sees the full jump of a grid map.
    m = FunctionMap.grid([0], [2], [2], 1)
    m.W[:, 0] = [0.0, 1.0]
    assert m.values([1.0 + 1e-9])[0] - m.values([1.0 - 1e-9])[0] == 1.0


# --- both maps -------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", [GRID, LATTICE])
def test_clamping_outside_the_box(kind):
    rng = np.random.default_rng(11)
    knots = [random_knots(rng, -1, 1, 4), random_knots(rng, 0, 5, 3), random_knots(rng, 2, 3, 5)]
    m = FunctionMap.from_knots(kind, knots, 2)
    m.W[:] = rng.normal(size=m.W.shape)
    X = rng.uniform(-10, 10, size=(200, 3))
    X[:3] = [[np.inf, -np.inf, 1e300], [-1e300, np.inf, -np.inf], [1.0, 5.0, 3.0]]
    np.testing.assert_array_equal(m.values_batch(X), m.values_batch(np.clip(X, m.lo, m.hi)))
    for x in X:
        idx, _ = feats(m, x)
        assert idx.min() >= 0 and idx.max() < m.n_rows


@pytest.mark.parametrize("kind", [GRID, LATTICE])
def test_nan_goes_to_lower_bound_in_kernel_and_is_refused_by_the_class(kind):
    m = FunctionMap.from_knots(kind, [[0, 1, 2], [3, 4]], 1)
    idx, w = feats(m, [np.nan, 3.5])
    idx0, w0 = feats(m, [0.0, 3.5])
    np.testing.assert_array_equal(idx, idx0)
    np.testing.assert_array_equal(w, w0)
    with pytest.raises(ValueError, match="NaN"):
        m.values([np.nan, 3.5])


def test_kaczmarz_hand_lattice_1d():
    # x = 0.25 on [0, 1]: weights (0.75, 0.25), sum of squares 0.625; target 1 from W = 0:
    # step 1 / 0.625 = 1.6, W = (1.2, 0.4)
    m = FunctionMap.lattice([0], [1], [2], 1)
    before = m.update(np.array([0.25]), 0, 1.0, 1.0)
    assert before == 0.0
    np.testing.assert_allclose(m.W[:, 0], [1.2, 0.4], rtol=1e-15)


def test_kaczmarz_hand_grid():
    m = FunctionMap.grid([0], [1], [2], 2, init=2.0)
    m.update(np.array([0.7]), 1, 6.0, 0.5)
    np.testing.assert_array_equal(m.W, [[2.0, 2.0], [2.0, 4.0]])


@pytest.mark.parametrize("kind", [GRID, LATTICE])
def test_kaczmarz_reaches_and_halves_towards_target(kind):
    rng = np.random.default_rng(13)
    knots = [random_knots(rng, 0, 1, 4), random_knots(rng, -2, 2, 3), random_knots(rng, 1, 3, 4)]
    m = FunctionMap.from_knots(kind, knots, 3)
    m.W[:] = rng.normal(size=m.W.shape)
    for _ in range(50):
        x = rng.uniform(m.lo, m.hi)
        a = int(rng.integers(3))
        target = rng.normal() * 5
        q = m.values(x)
        assert m.update(x, a, target, 0.5) == pytest.approx(q[a], abs=1e-12)
        q_half = m.values(x)
        assert q_half[a] == pytest.approx(q[a] + 0.5 * (target - q[a]), abs=1e-12)
        m.update(x, a, target, 1.0)
        q_new = m.values(x)
        assert q_new[a] == pytest.approx(target, abs=1e-12)
        others = [b for b in range(3) if b != a]
        np.testing.assert_array_equal(q_new[others], q[others])


@pytest.mark.parametrize("kind", [GRID, LATTICE])
def test_values_batch_matches_values(kind):
    rng = np.random.default_rng(17)
    m = FunctionMap.from_knots(kind, [random_knots(rng, 0, 1, 5), random_knots(rng, 0, 2, 4)], 4)
    m.W[:] = rng.normal(size=m.W.shape)
    X = rng.uniform(-0.5, 2.5, size=(64, 2))
    out = m.values_batch(X)
    assert out.shape == (64, 4)
    np.testing.assert_array_equal(out, np.stack([m.values(x) for x in X]))
    # by hand from the features
    for x, row in zip(X, out, strict=True):
        idx, w = feats(m, x)
        np.testing.assert_allclose(row, w @ m.W[idx], rtol=0, atol=1e-14)


@njit
def _greedy_sweep(kind, X, knots, counts, strides, W, target, alpha):
    """A miniature Q-learning loop: the kernels compose inside njit code."""
    idx = np.empty(counts.shape[0] + 1, dtype=np.int64)
    w = np.empty(counts.shape[0] + 1)
    q = np.empty(W.shape[1])
    chosen = np.empty(X.shape[0], dtype=np.int64)
    for r in range(X.shape[0]):
        k = features(kind, X[r], knots, counts, strides, idx, w)
        q_values(W, idx, w, k, q)
        a = np.argmax(q)
        chosen[r] = a
        kaczmarz_update(W, idx, w, k, a, target, alpha)
    return chosen


@pytest.mark.parametrize("kind", [GRID, LATTICE])
def test_kernels_compose_inside_njit(kind):
    rng = np.random.default_rng(19)
    m1 = FunctionMap.from_knots(kind, [random_knots(rng, 0, 1, 4), np.linspace(0, 1, 5)], 3)
    m1.W[:] = rng.normal(size=m1.W.shape)
    m2 = FunctionMap(kind, m1.knots, m1.counts, m1.strides, m1.W.copy(), 3)
    X = rng.uniform(0, 1, size=(100, 2))
    chosen = _greedy_sweep(kind, X, m1.knots, m1.counts, m1.strides, m1.W, 1.5, 0.3)
    for x, a in zip(X, chosen, strict=True):
        q = m2.values(x)
        assert a == int(np.argmax(q))
        m2.update(x, a, 1.5, 0.3)
    np.testing.assert_allclose(m1.W, m2.W, rtol=0, atol=1e-13)


# --- property tests of the feature weights ---------------------------------------------------


@st.composite
def maps_and_points(draw, kind):
    dim = draw(st.integers(1, 6))
    knots = []
    for _ in range(dim):
        start = draw(st.floats(-100, 100))
        gaps = draw(st.lists(st.floats(0.01, 10.0), min_size=1, max_size=5))
        knots.append(start + np.r_[0.0, np.cumsum(gaps)])
    m = FunctionMap.from_knots(kind, knots, 1)
    span = m.hi - m.lo
    coords = [draw(st.floats(-0.5, 1.5)) for _ in range(dim)]
    snap = draw(st.lists(st.booleans(), min_size=dim, max_size=dim))
    x = m.lo + np.array(coords) * span
    for d in range(dim):  # some coordinates exactly on a knot
        if snap[d]:
            x[d] = knots[d][draw(st.integers(0, len(knots[d]) - 1))]
    return m, knots, x


@settings(max_examples=80, deadline=None)
@given(maps_and_points(LATTICE))
def test_lattice_weight_invariants(case):
    m, knots, x = case
    dim = m.dim
    idx, w = feats(m, x)
    assert len(idx) == dim + 1
    assert np.all(w >= 0.0)
    assert abs(w.sum() - 1.0) <= 1e-12
    assert idx.min() >= 0 and idx.max() < m.n_rows
    # Kuhn simplex: from the base corner, each step adds one unit in a new dimension
    multi = np.stack(np.unravel_index(idx, m.counts), axis=1)
    steps = np.diff(multi, axis=0)
    assert np.all(steps.sum(axis=1) == 1) and np.all(steps >= 0)
    assert np.all(steps.sum(axis=0) == 1)
    xc = np.clip(x, m.lo, m.hi)
    for d in range(dim):
        assert knots[d][multi[0, d]] <= xc[d] <= knots[d][multi[-1, d]]
    # barycentric combination of the vertices gives back the (clamped) point
    verts = np.array([[knots[d][j] for d, j in enumerate(row)] for row in multi])
    np.testing.assert_allclose(w @ verts, xc, rtol=0, atol=1e-12 * (1 + np.abs(xc).max()))


@settings(max_examples=60, deadline=None)
@given(maps_and_points(GRID))
def test_grid_weight_invariants(case):
    m, knots, x = case
    idx, w = feats(m, x)
    assert w.tolist() == [1.0]
    assert 0 <= idx[0] < m.n_rows
    cell = np.unravel_index(idx[0], m.counts - 1)
    xc = np.clip(x, m.lo, m.hi)
    for d, i in enumerate(cell):
        last = len(knots[d]) - 2
        assert knots[d][i] <= xc[d]
        assert xc[d] < knots[d][i + 1] or (i == last and xc[d] == knots[d][-1])


# --- validation ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("knots", "match"),
    [
        ([[0, 1, 1]], "strictly increasing"),
        ([[0, 2, 1]], "strictly increasing"),
        ([[0]], "at least 2"),
        ([[0, np.nan, 2]], "finite"),
        ([[0, np.inf]], "finite"),
        ([[[0, 1], [2, 3]]], "1-D"),
        ([], "dimensions"),
        ([[0, 1]] * 9, "dimensions"),
    ],
)
def test_from_knots_rejects_bad_knots(knots, match):
    with pytest.raises(ValueError, match=match):
        FunctionMap.from_knots(LATTICE, knots, 2)


def test_constructors_reject_bad_arguments():
    with pytest.raises(ValueError, match="cells"):
        FunctionMap.grid([0, 0], [1, 1], [3, 0], 2)
    with pytest.raises(ValueError, match="cells"):
        FunctionMap.grid([0, 0], [1, 1], [3.5, 2], 2)
    with pytest.raises(ValueError, match="points"):
        FunctionMap.lattice([0, 0], [1, 1], [3, 1], 2)
    with pytest.raises(ValueError, match="lo < hi"):
        FunctionMap.lattice([0, 1], [1, 1], [3, 3], 2)
    with pytest.raises(ValueError, match="shapes"):
        FunctionMap.lattice([0, 0], [1, 1, 1], [3, 3], 2)
    with pytest.raises(ValueError, match="finite"):
        FunctionMap.grid([0, -np.inf], [1, 1], [3, 3], 2)
    with pytest.raises(ValueError, match="n_actions"):
        FunctionMap.grid([0], [1], [3], 0)
    with pytest.raises(ValueError, match="kind"):
        FunctionMap.from_knots(2, [[0, 1]], 1)
    m = FunctionMap.lattice([0, 0], [1, 1], [3, 3], 2)
    with pytest.raises(ValueError, match="W must be"):
        FunctionMap(LATTICE, m.knots, m.counts, m.strides, np.zeros((8, 2)), 2)
    with pytest.raises(ValueError, match="strides"):
        FunctionMap(GRID, m.knots, m.counts, m.strides, np.zeros((4, 2)), 2)


def test_methods_reject_bad_arguments():
    m = FunctionMap.lattice([0, 0], [1, 1], [3, 3], 2)
    with pytest.raises(ValueError, match="shape"):
        m.values(np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        m.values_batch(np.zeros(2))
    with pytest.raises(ValueError, match="action"):
        m.update(np.zeros(2), 2, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        m.update(np.zeros(2), 0, np.nan, 1.0)
