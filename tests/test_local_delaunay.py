"""The vectorised one rings of the point-cloud Laplacian against one Qhull call per point."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay, QhullError

from corrkit.local_delaunay import local_delaunay_faces


def _qhull_rings(uv: np.ndarray, valid: np.ndarray) -> list[set]:
    """Per centre, its one-ring triangles as frozensets of neighbour columns (the reference)."""
    rings = []
    for i in range(len(uv)):
        cols = np.flatnonzero(valid[i])
        ring: set = set()
        if len(cols) >= 2:
            try:
                tri = Delaunay(np.vstack([[0.0, 0.0], uv[i, cols]])).simplices
            except QhullError:
                tri = np.zeros((0, 3), dtype=int)
            for t in tri[(tri == 0).any(axis=1)]:
                ring.add(frozenset(int(cols[c - 1]) for c in t if c != 0))
        rings.append(ring)
    return rings


def _rings(uv: np.ndarray, valid: np.ndarray) -> list[set]:
    rows, a, b = local_delaunay_faces(uv, valid)
    rings: list[set] = [set() for _ in range(len(uv))]
    for r, x, y in zip(rows, a, b, strict=True):
        rings[r].add(frozenset((int(x), int(y))))
    return rings


@pytest.mark.parametrize("case", ["interior", "boundary", "dropped"])
def test_one_rings_are_those_of_qhull(case):
    rng = np.random.default_rng(1)
    n, k = 400, 30
    uv = rng.normal(size=(n, k, 2)) * rng.uniform(0.5, 2.0, (n, 1, 1))
    valid = np.ones((n, k), dtype=bool)
    if case == "boundary":  # every centre at or near the edge of its neighbourhood
        uv[..., 0] = np.abs(uv[..., 0]) + rng.uniform(-0.3, 0.3, (n, 1))
    if case == "dropped":  # some neighbours left out, a few rows with 0-3 left
        valid = rng.uniform(size=(n, k)) > 0.4
        valid[:20] = False
        valid[:20, :rng.integers(0, 4)] = True
    got, want = _rings(uv, valid), _qhull_rings(uv, valid)
    assert sum(len(r) for r in want) > n  # the cases make triangles
    assert got == want


def test_rings_are_oriented_and_cover_the_disc_around_an_interior_centre():
    """A centre inside a regular hexagon (jittered): six triangles, all counter-clockwise."""
    ang = np.arange(6) * np.pi / 3 + np.random.default_rng(2).uniform(-0.1, 0.1, 6)
    uv = np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]
    rows, a, b = local_delaunay_faces(uv, np.ones((1, 6), dtype=bool))
    assert len(rows) == 6
    cross = uv[0, a, 0] * uv[0, b, 1] - uv[0, a, 1] * uv[0, b, 0]
    assert (cross > 0).all()


def test_collinear_neighbourhoods_make_no_triangle():
    uv = np.stack([np.linspace(-2, 2, 9), np.zeros(9)], axis=1)[None]
    rows, _, _ = local_delaunay_faces(uv, np.ones((1, 9), dtype=bool))
    assert len(rows) == 0


def test_the_surface_laplacian_equals_the_loop_on_a_sampled_sphere():
    """The product's Laplacian against the loop it replaced: the same triangles, and the same
    matrix (to rounding) when the package gets them in the same order. (The package's intrinsic
    Delaunay flips depend on the order of the triangles, so the two orders differ slightly.)"""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from point_cloud_laplacian_speed import canonical, loop_faces, soup_laplacian

    from corrkit import pointcloud as pc
    from corrkit.geometry import tangent_frames

    rng = np.random.default_rng(3)
    P = rng.normal(size=(1500, 3)) * [1.0, 1.0, 0.6]
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    N = pc.estimate_normals(P)
    _, idx, keep = pc.surface_neighbours(P, N, pc.POINT_CLOUD_NEIGHBORS)
    t1, t2 = tangent_frames(N)
    D = P[idx] - P[:, None, :]
    rows, a, b = local_delaunay_faces(np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], -1),
                                      keep)
    F = np.stack([rows, idx[rows, a], idx[rows, b]], axis=1)
    F_loop = loop_faces(P, N)
    assert np.array_equal(canonical(F), canonical(F_loop))
    W, A = pc.surface_point_cloud_laplacian(P, N)
    W1, A1 = soup_laplacian(P, F)
    assert abs(W - W1).max() <= 1e-10 * abs(W1).max() and np.allclose(A.diagonal(), A1.diagonal(), rtol=1e-12)
    W2, A2 = soup_laplacian(P, canonical(F))
    W3, A3 = soup_laplacian(P, canonical(F_loop))
    assert abs(W2 - W3).max() <= 1e-10 * abs(W3).max()
    assert np.allclose(A2.diagonal(), A3.diagonal(), rtol=1e-10)
