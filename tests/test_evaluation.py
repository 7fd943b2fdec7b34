"""Tests of corrkit.evaluation against closed forms (plane, sphere) and exact invariants."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from corrkit import evaluation as ev
from corrkit.geometry import boundary_vertices, cotan_laplacian, gradient_operator
from corrkit.shape import Shape


def grid_mesh(nx: int = 41, size: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat square ``[-size/2, size/2]^2`` grid with alternating diagonals (no preferred direction)."""
    x = np.linspace(-size / 2, size / 2, nx)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    idx = np.arange(nx * nx).reshape(nx, nx)
    F = []
    for i in range(nx - 1):
        for j in range(nx - 1):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            F += [[a, b, c], [a, c, d]] if (i + j) % 2 == 0 else [[a, b, d], [b, c, d]]
    return V, np.array(F)


def icosphere(level: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere by ``level`` midpoint subdivisions (``10 * 4**level + 2`` vertices)."""
    t = (1 + 5**0.5) / 2
    V = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float
    )  # fmt: skip
    F = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    )  # fmt: skip
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(level):
        V, F = _subdivide(V, F)
    return V, F


def _subdivide(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One 1-to-4 midpoint subdivision, new vertices projected onto the unit sphere."""
    verts = list(V)
    mids: dict[tuple[int, int], int] = {}
    newF = []
    for tri in F:
        m = []
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            key = (min(a, b), max(a, b))
            if key not in mids:
                p = verts[a] + verts[b]
                mids[key] = len(verts)
                verts.append(p / np.linalg.norm(p))
            m.append(mids[key])
        a, b, c = tri
        ab, bc, ca = m
        newF += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
    return np.array(verts), np.array(newF)


@pytest.fixture(scope="module")
def sphere():
    return icosphere(4)


@pytest.fixture(scope="module")
def small_sphere():
    """A 642-vertex icosphere and its all-pairs (symmetrised) heat geodesics."""
    V, F = icosphere(3)
    return V, F, ev.all_pairs_geodesics((V, F))


# --------------------------------------------------------------------------------- operators


def test_gradient_operator_reproduces_cotan_laplacian_and_linear_gradients(sphere):
    V, F = sphere
    G, area = gradient_operator(V, F)
    W, _ = cotan_laplacian(V, F)
    W2 = G.T @ sp.diags(np.repeat(area, 3)) @ G
    assert abs(W - W2).max() < 1e-12 * abs(W).max()
    # On a flat mesh the gradient of a linear function is exact.
    Vp, Fp = grid_mesh(11)
    Gp, _ = gradient_operator(Vp, Fp)
    a = np.array([0.3, -1.7, 0.0])
    g = (Gp @ (Vp @ a)).reshape(-1, 3)
    assert np.allclose(g, a, atol=1e-12)


def test_boundary_vertices_of_grid():
    V, F = grid_mesh(11)
    b = boundary_vertices(F)
    on_edge = np.isclose(np.abs(V[:, :2]).max(axis=1), 1.0)
    assert set(b) == set(np.flatnonzero(on_edge))
    assert len(boundary_vertices(icosphere(1)[1])) == 0


# --------------------------------------------------------------------------------- geodesics


def test_heat_geodesics_on_unit_sphere(sphere):
    """Great-circle distances arccos(p.q) on a 2,562-vertex icosphere, t = h^2.

    Measured: mean absolute error 0.0133 (0.88% of the mean distance), max 0.035 (the heat method
    slightly underestimates). The bounds below leave ~50% margin.
    """
    V, F = sphere
    src = np.arange(0, len(V), 37)
    D = ev.geodesic_distances_from((V, F), src)
    exact = np.arccos(np.clip(V[src] @ V.T, -1, 1))
    err = np.abs(D - exact)
    assert D.shape == (len(src), len(V))
    assert np.all(D[np.arange(len(src)), src] == 0)
    assert err.mean() < 0.02
    assert err.max() < 0.05
    assert err.mean() / exact.mean() < 0.013


def test_heat_geodesics_on_flat_grid_interior():
    """Euclidean distances between interior points of a flat 41x41 grid (side 2, h = 0.05).

    Sources and targets in the central square |x|,|y| < 0.5, Neumann boundary. Measured: mean
    relative error 2.2%, max relative error 31% (at one edge length from the source), max
    absolute error 0.023 (= 0.46 h). For pairs at least 5 edge lengths apart: max relative error
    7.4%, mean 1.6%; at least 10 apart: max 4.3%, mean 1.3%.
    """
    V, F = grid_mesh(41)
    inner = np.flatnonzero(np.abs(V[:, :2]).max(axis=1) < 0.5)
    solver = ev.geodesic_solver((V, F))
    D = solver.distances(inner)[:, inner]
    exact = np.linalg.norm(V[inner][:, None] - V[inner][None], axis=2)
    off = exact > 0
    rel = np.abs(D - exact)[off] / exact[off]
    assert np.abs(D - exact).max() < 0.035
    assert rel.mean() < 0.03
    far = exact[off] >= 5 * 0.05
    assert rel[far].max() < 0.10 and rel[far].mean() < 0.02
    farther = exact[off] >= 10 * 0.05
    assert rel[farther].max() < 0.06


def test_chunking_and_mixed_boundary_and_components():
    V, F = grid_mesh(15)
    s = ev.HeatGeodesics(V, F)
    src = np.array([0, 7, 100, 224])
    assert np.allclose(s.distances(src, chunk=1), s.distances(src, chunk=3))
    mixed = ev.HeatGeodesics(V, F, boundary="mixed").distances(src)
    exact = np.linalg.norm(V[src][:, None] - V[None], axis=2)
    assert np.abs(mixed - exact).max() < 2.0 / 14  # below one edge length (measured 0.76 h)
    # Two disjoint copies: distances across components are infinite.
    V2 = np.concatenate([V, V + [5.0, 0, 0]])
    F2 = np.concatenate([F, F + len(V)])
    D = ev.HeatGeodesics(V2, F2).distances([3, len(V) + 3])
    assert np.isinf(D[0, len(V):]).all() and np.isinf(D[1, : len(V)]).all()
    assert np.allclose(D[0, : len(V)], D[1, len(V):])
    with pytest.raises(ValueError):
        ev.HeatGeodesics(V, F, boundary="bogus")
    with pytest.raises(IndexError):
        s.distances([len(V)])


def test_all_pairs_symmetric_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    V, F = icosphere(2)
    shape = Shape(V, F, name="sphere")
    D = ev.all_pairs_geodesics(shape)
    assert D.dtype == np.float32 and D.shape == (len(V), len(V))
    assert np.array_equal(D, D.T) and np.all(np.diag(D) == 0)
    files = list((tmp_path / "geodesic").glob("*.npy"))
    assert len(files) == 1 and shape.content_key in files[0].name
    assert not list((tmp_path / "geodesic").glob("*.tmp"))
    # A second call reads the file; a corrupt file is replaced by a recomputation.
    np.save(files[0], np.zeros((3, 3), dtype=np.float32))
    D2 = ev.all_pairs_geodesics(shape)
    assert np.array_equal(D, D2)
    assert np.load(files[0]).shape == D.shape
    exact = np.arccos(np.clip(V @ V.T, -1, 1))
    assert np.abs(D - exact).mean() < 0.05  # 162 vertices: coarse (measured 0.039)
    raw = ev.all_pairs_geodesics((V, F), symmetric=False)
    assert np.allclose(0.5 * (raw + raw.T), D, atol=1e-6)


# --------------------------------------------------------------------------------- errors


def test_geodesic_error_identity_permutation_and_closed_form(small_sphere):
    V, F, D = small_sphere
    n = len(V)
    gt = np.arange(n)
    assert ev.mean_geodesic_error(np.arange(n), gt, gt, distances=D, area=4 * np.pi) == 0.0
    # Target = permuted copy: target vertex j is source vertex perm[j]; exact map p2p = perm.
    perm = np.random.default_rng(0).permutation(n)
    gt_target = np.argsort(perm)  # target index of source vertex i
    assert ev.mean_geodesic_error(perm, gt, gt_target, distances=D, area=4 * np.pi) == 0.0
    # A map sending every vertex to its antipode: error pi / sqrt(4 pi) at every line.
    antipode = np.argmin(V @ V.T, axis=1)
    err = ev.geodesic_errors(antipode, gt, gt, distances=D, area=4 * np.pi)
    assert np.allclose(err, np.pi / np.sqrt(4 * np.pi), rtol=0.03)
    # The solver path (one-sided distances) and the symmetrised matrix agree to the asymmetry.
    shape = Shape(V, F)
    solver = ev.geodesic_solver(shape)
    p2p = np.roll(np.arange(n), 5)
    e1 = ev.geodesic_errors(p2p, gt[:50], gt[:50], distances=solver, area=shape.area)
    e2 = ev.geodesic_errors(p2p, gt[:50], gt[:50], distances=D, area=shape.area)
    assert np.abs(e1 - e2).max() < 0.01 and np.abs(e1 - e2).mean() < 0.002


def test_per_vertex_error():
    out = ev.per_vertex_error(np.array([1.0, 3.0, 5.0]), np.array([2, 2, 0]), 4)
    assert out[0] == 5.0 and out[2] == 2.0
    assert np.isnan(out[1]) and np.isnan(out[3])


def test_cqc_curve_and_auc():
    rng = np.random.default_rng(1)
    T = 0.25
    err = rng.uniform(0, T, 200_000)
    thr, frac = ev.cqc_curve(err)
    assert thr[0] == 0 and np.isclose(thr[-1], T) and len(thr) == 101
    assert np.all(np.diff(frac) >= 0)
    assert np.allclose(frac, thr / T, atol=0.005)  # uniform errors: a straight line
    assert abs(ev.cqc_auc(err, T) - 0.5) < 0.005
    assert ev.cqc_auc(np.zeros(10)) == 1.0
    assert ev.cqc_auc(np.full(10, 0.3)) == 0.0
    # The closed form equals the trapezoid rule on a fine grid.
    err = rng.exponential(0.05, 5000)
    thr, frac = ev.cqc_curve(err, thresholds=np.linspace(0, T, 20001))
    trap = float(np.sum(0.5 * (frac[1:] + frac[:-1]) * np.diff(thr))) / T
    assert abs(trap - ev.cqc_auc(err, T)) < 1e-4
    # Threshold ties count as matched (<=).
    assert ev.cqc_curve(np.array([0.0, 0.1]), np.array([0.0, 0.1]))[1].tolist() == [0.5, 1.0]


# --------------------------------------------------------------------------------- map quality


def test_dirichlet_smoothness_invariants(sphere):
    V, F = sphere
    n = len(V)
    M = Shape(V, F)
    assert np.isclose(ev.map_smoothness(np.arange(n), M, M), 1.0, atol=1e-12)
    # A permuted copy of the mesh with the exact map scores the same value.
    perm = np.random.default_rng(2).permutation(n)
    inv = np.argsort(perm)
    N = Shape(V[perm], inv[F])
    assert np.isclose(ev.map_smoothness(perm, M, N), 1.0, atol=1e-12)
    # Scale invariance in both shapes.
    assert np.isclose(ev.map_smoothness(perm, Shape(3 * V, F), Shape(0.5 * V[perm], inv[F])), 1.0)
    # A noisy map is rougher.
    noisy = perm.copy()
    flip = np.random.default_rng(3).random(n) < 0.05
    noisy[flip] = np.random.default_rng(4).integers(0, n, flip.sum())
    assert ev.map_smoothness(noisy, M, N) > 1.5
    # The constant map has zero energy (the documented caveat).
    assert abs(ev.map_smoothness(np.zeros(n, dtype=int), M, N)) < 1e-12


def test_coverage_and_bijectivity(small_sphere):
    V, F, D = small_sphere
    n = len(V)
    M = Shape(V, F)
    ident = np.arange(n)
    assert ev.coverage(ident, n) == 1.0
    assert ev.coverage(ident, n, M.mass) == pytest.approx(1.0)
    assert ev.bijectivity(ident, n) == 1.0
    assert ev.bijectivity(np.random.default_rng(0).permutation(n), n) == 1.0
    const = np.zeros(n, dtype=int)
    assert ev.coverage(const, n) == 1 / n
    assert ev.bijectivity(const, n) == 1 / n
    assert ev.coverage(const, n, M.mass) == pytest.approx(M.mass[0] / M.mass.sum())
    # A target with 3 vertices mapped injectively into a source with 10: perfectly bijective.
    assert ev.bijectivity(np.array([4, 7, 1]), 10) == 1.0
    assert ev.coverage(np.array([4, 7, 1]), 10) == 0.3
    perm = np.random.default_rng(5).permutation(n)
    mean, exact = ev.roundtrip_error(perm, np.argsort(perm), D, 4 * np.pi)
    assert mean == 0.0 and exact == 1.0


def test_evaluate_map_keys(small_sphere):
    V, F, D = small_sphere
    M = Shape(V, F)
    out = ev.evaluate_map(np.arange(len(V)), M, M, np.arange(len(V)), np.arange(len(V)), distances=D)
    assert out["mean"] == 0 and out["auc"] == 1 and out["coverage"] == 1
    assert out["smoothness"] == pytest.approx(1.0)
    assert set(ev.evaluate_map(np.arange(len(V)), M, M)) == {
        "smoothness", "coverage", "coverage_area", "bijectivity"
    }


def test_all_pairs_refuses_huge_meshes():
    V, F = icosphere(1)
    with pytest.raises(ValueError, match="GB"):
        ev.all_pairs_geodesics((V, F), max_vertices=10)


def test_the_geodesic_solvers_keep_their_public_path():
    """They live in corrkit.geodesics since tidy16; docs/library.md lists them under corrkit.evaluation."""
    from corrkit import geodesics

    for name in ("HeatGeodesics", "geodesic_solver", "geodesic_distances_from", "all_pairs_geodesics"):
        assert getattr(ev, name) is getattr(geodesics, name)
