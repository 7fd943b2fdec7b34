"""Discrete differential geometry on triangle meshes, as plain functions on arrays.

Conventions: ``V`` is an ``(n, 3)`` float64 array of vertex positions, ``F`` an ``(f, 3)`` integer
array of 0-based vertex indices per triangle.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area of every triangle, shape ``(f,)``."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit normal of every triangle (right-hand rule on the vertex order), shape ``(f, 3)``."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(norm, 1e-300)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape ``(n, 3)``."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    out = np.zeros_like(V)
    for c in range(3):
        np.add.at(out, F[:, c], n)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return out / np.maximum(norm, 1e-300)


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangent vectors ``(t1, t2)``, ``(n, 3)`` each, per normal ``(n, 3)`` (any length),
    with ``(t1, t2, n)`` right-handed: ``t1 x t2`` is the unit normal."""
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, helper)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    return t1, np.cross(n, t1)


def edge_counts(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges ``(e, 2)`` with ``i < j``, sorted, and how many triangles use each ``(e,)``."""
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]).astype(np.int64)
    E.sort(axis=1)
    # One int64 key per edge: np.unique on keys is ~20x faster than on rows (axis=0) at 150k vertices.
    n = int(E.max()) + 1 if len(E) else 1
    keys, counts = np.unique(E[:, 0] * n + E[:, 1], return_counts=True)
    return np.stack([keys // n, keys % n], axis=1), counts


def edges(F: np.ndarray) -> np.ndarray:
    """Unique undirected edges ``(e, 2)`` with ``i < j``."""
    return edge_counts(F)[0]


def boundary_vertices(F: np.ndarray, n: int | None = None) -> np.ndarray:
    """Vertices on a boundary edge (an edge used by exactly one triangle), sorted ``(b,)`` int64."""
    E, counts = edge_counts(np.asarray(F, dtype=np.int64))
    return np.unique(E[counts == 1].ravel())


def mean_edge_length(V: np.ndarray, F: np.ndarray) -> float:
    """Mean length of the unique edges."""
    E = edges(F)
    return float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())


def cotan_laplacian(V: np.ndarray, F: np.ndarray) -> tuple[sp.csr_matrix, sp.dia_matrix]:
    """Cotangent stiffness matrix and lumped (Voronoi-mixed) mass matrix (Meyer et al. 2003).

    Returns ``(W, A)``: ``W`` is the ``(n, n)`` symmetric positive semi-definite stiffness matrix
    with ``W[i, j] = -(cot a_ij + cot b_ij) / 2`` off the diagonal and zero row sums, and ``A`` the
    ``(n, n)`` diagonal mass matrix of mixed Voronoi areas (sum = total surface area). The
    Laplace-Beltrami operator is ``A^{-1} W``; eigenpairs solve ``W phi = lambda A phi``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = V.shape[0]
    i0, i1, i2 = F[:, 0], F[:, 1], F[:, 2]
    # Edge vectors opposite each corner.
    e0 = V[i2] - V[i1]  # opposite corner 0
    e1 = V[i0] - V[i2]  # opposite corner 1
    e2 = V[i1] - V[i0]  # opposite corner 2
    l0, l1, l2 = (np.einsum("ij,ij->i", e, e) for e in (e0, e1, e2))
    double_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    safe = np.maximum(double_area, 1e-300)
    # cot of the angle at corner c = (dot of the two adjacent edges) / (2 * area)
    cot0 = -np.einsum("ij,ij->i", e1, e2) / safe
    cot1 = -np.einsum("ij,ij->i", e2, e0) / safe
    cot2 = -np.einsum("ij,ij->i", e0, e1) / safe

    rows = np.concatenate([i1, i2, i2, i0, i0, i1])
    cols = np.concatenate([i2, i1, i0, i2, i1, i0])
    vals = -0.5 * np.concatenate([cot0, cot0, cot1, cot1, cot2, cot2])
    W = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    W = (W - sp.diags(np.asarray(W.sum(axis=1)).ravel())).tocsr()
    W.sum_duplicates()

    # Mixed Voronoi areas (Meyer et al. 2003, Fig. 4): Voronoi for non-obtuse triangles,
    # area/2 at an obtuse corner and area/4 at the two others.
    area = 0.5 * double_area
    voronoi = np.stack(
        [(l1 * cot1 + l2 * cot2) / 8.0, (l2 * cot2 + l0 * cot0) / 8.0, (l0 * cot0 + l1 * cot1) / 8.0],
        axis=1,
    )
    # Voronoi corner c gets edges adjacent to c: corner0 touches e1 (opp 1) and e2 (opp 2).
    cots = np.stack([cot0, cot1, cot2], axis=1)
    obtuse_corner = cots < 0
    any_obtuse = obtuse_corner.any(axis=1)
    mixed = np.where(any_obtuse[:, None], np.where(obtuse_corner, area[:, None] / 2, area[:, None] / 4), voronoi)
    mass = np.zeros(n)
    for c in range(3):
        np.add.at(mass, F[:, c], mixed[:, c])
    # Isolated vertices would get zero mass; keep the matrix positive definite.
    tiny = mass <= 0
    if tiny.any():
        mass[tiny] = max(float(mass[~tiny].mean()) if (~tiny).any() else 1.0, 1e-12) * 1e-8
    A = sp.diags(mass).tocsr()
    return W, A


def farthest_point_sampling(V: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Euclidean farthest-point sampling of ``count`` vertex indices.

    Starts from a vertex drawn with ``numpy.random.default_rng(seed)`` and greedily adds the vertex
    farthest from those chosen so far. Deterministic for a given seed. Returns ``(count,)`` int64.
    """
    n = V.shape[0]
    count = int(min(count, n))
    rng = np.random.default_rng(seed)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = int(rng.integers(n))
    # Squared distances (same argmax/minimum as the distances) on the (3, n) coordinate rows, into
    # preallocated buffers: four array operations and no temporary arrays per sample.
    P = np.ascontiguousarray(np.asarray(V, dtype=np.float64).T)
    diff, square = np.empty_like(P), np.empty(n)

    def sq_dist(i: int, out: np.ndarray) -> np.ndarray:
        np.subtract(P, P[:, i : i + 1], out=diff)
        np.multiply(diff, diff, out=diff)
        np.add(diff[0], diff[1], out=out)
        out += diff[2]
        return out

    dist = sq_dist(chosen[0], np.empty(n))
    for s in range(1, count):
        chosen[s] = int(dist.argmax())
        np.minimum(dist, sq_dist(chosen[s], square), out=dist)
    return chosen


def connected_components(n: int, F: np.ndarray) -> np.ndarray:
    """Component label of every vertex (vertices in no face get their own label)."""
    from scipy.sparse.csgraph import connected_components as cc

    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]]])
    G = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    return cc(G, directed=False)[1]


def nonmanifold_edge_count(F: np.ndarray) -> int:
    """Number of undirected edges shared by more than two triangles."""
    return int((edge_counts(F)[1] > 2).sum())


def gradient_operator(V: np.ndarray, F: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Per-face gradient of piecewise-linear vertex functions.

    Returns ``(G, face_area)``: ``G`` is a sparse ``(3 f, n)`` matrix such that
    ``(G @ u).reshape(f, 3)[t]`` is the (constant) 3D gradient of ``u`` on triangle ``t``, and
    ``face_area`` is ``(f,)``. With ``Af = diag(repeat(face_area, 3))``, ``G.T @ Af @ G`` is the
    cotangent stiffness matrix ``W`` of :func:`corrkit.geometry.cotan_laplacian`, and
    ``G.T @ Af @ X`` is the integrated divergence of a face vector field ``X`` (``(3 f,)``)
    with the sign convention ``W phi = G^T Af X`` for ``grad phi ~ X``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n, f = len(V), len(F)
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    double_area = np.linalg.norm(normal, axis=1)
    safe = np.maximum(double_area, 1e-300)
    unit = normal / safe[:, None]
    rows, cols, vals = [], [], []
    base = 3 * np.arange(f)
    # grad of the hat function of corner c = (n x e_c) / (2 a), e_c the opposite edge (CCW).
    for c, edge in enumerate((p2 - p1, p0 - p2, p1 - p0)):
        g = np.cross(unit, edge) / safe[:, None]
        for d in range(3):
            rows.append(base + d)
            cols.append(F[:, c])
            vals.append(g[:, d])
    G = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * f, n)
    )
    return G, 0.5 * double_area
