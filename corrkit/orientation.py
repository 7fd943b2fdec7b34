"""Globally consistent signs for a point cloud's normals, from its winding-number field.

An oriented point cloud with areas ``a_j`` defines the generalized winding number (Jacobson et al.
2013; Barill et al., "Fast winding numbers for soups and clouds", 2018)

    w(q) = sum_j a_j (p_j - q) . n_j / (4 pi |p_j - q|^3),

which is 1 inside a closed surface and 0 outside, so it *increases inward*: with outward normals,
``n_i . grad w(p_i) < 0`` at every point (the gradient of the other points' field). That
gradient is a sum of dipole fields, and its sign condition couples every pair of points:

    n_i . grad w_j(p_i) = a_j (3 (d . n_i)(d . n_j) / r^5 - n_i . n_j / r^3) / (4 pi),  d = p_i - p_j.

Two neighbours on one sheet (``d`` along the surface) want equal signs; two points that face each
other across a gap (``d`` along both normals: two body parts that touch) want *opposite* signs,
which is what the parts' true normals have. A spanning tree of unsigned normals (Hoppe et al.
1992) instead propagates one sign across the gap and flips one part. Choosing the signs ``s`` that
make ``s^T M s`` smallest, ``M_ij = a_i a_j (3 (d . n_i)(d . n_j) / r^5 - n_i . n_j / r^3)``, is
the dipole-propagation idea of Metzer et al. ("Orienting point clouds with dipole propagation",
SIGGRAPH 2021) in its plainest form; corrkit keeps the near field (each point's ``k`` nearest),
where the coupling decays as ``1 / r^3``, and fixes each connected piece's global sign by its
enclosed volume (outward: ``sum a_i n_i . (p_i - c) > 0``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

#: Neighbours whose dipole coupling is kept (the near field).
DIPOLE_NEIGHBOURS = 30


def point_areas(P: np.ndarray, k: int = 6) -> np.ndarray:
    """Per-point areas ``pi r^2 / 2`` from the mean distance ``r`` to the ``k`` nearest points
    (a hexagonal sampling of spacing ``r`` has ``sqrt(3)/2 r^2`` per point, about this). Their
    scale cancels in the sign test; only their relative sizes matter."""
    from .pointcloud import knn

    r = knn(P, k)[0].mean(axis=1)
    return 0.5 * np.pi * r ** 2


def dipole_coupling(P: np.ndarray, N: np.ndarray, k: int = DIPOLE_NEIGHBOURS,
                    areas: np.ndarray | None = None) -> sp.csr_matrix:
    """The symmetric coupling ``M (n, n)`` of the signs (module docstring) over each point's ``k``
    nearest points (an edge present either way is kept both ways), ``n . grad w`` units."""
    from .pointcloud import knn, unit_normals

    P = np.asarray(P, dtype=np.float64)
    N = unit_normals(N)
    a = point_areas(P) if areas is None else np.asarray(areas, dtype=np.float64)
    dist, idx = knn(P, k)
    n, k = idx.shape
    D = P[:, None, :] - P[idx]
    r = np.maximum(dist, 1e-300)
    m = a[:, None] * a[idx] * (3.0 * np.einsum("nkd,nd->nk", D, N) * np.einsum("nkd,nkd->nk", D, N[idx]) / r ** 5
                              - np.einsum("nd,nkd->nk", N, N[idx]) / r ** 3)
    rows, cols = np.repeat(np.arange(n), k), idx.ravel()
    # The formula is symmetric in i and j: keep each unordered pair once, then mirror it.
    lo, hi = np.minimum(rows, cols), np.maximum(rows, cols)
    _, first = np.unique(lo * n + hi, return_index=True)
    M = sp.coo_matrix((m.ravel()[first], (lo[first], hi[first])), shape=(n, n)).tocsr()
    return (M + M.T).tocsr()


def descend_signs(M: sp.csr_matrix, s: np.ndarray, max_sweeps: int = 500) -> np.ndarray:
    """Signs ``s`` flipped until no single flip lowers ``s^T M s`` (a local minimum).

    A point is *wrong* when ``s_i (M s)_i > 0``: its flip lowers the energy by ``4 s_i (M s)_i``.
    Each sweep flips the wrong points that are more wrong than all their wrong neighbours (no two
    neighbours at once, so every sweep lowers the energy and the descent ends)."""
    s = np.where(np.asarray(s) < 0, -1.0, 1.0)
    G = M.copy()
    G.data = np.ones_like(G.data)
    for _ in range(max_sweeps):
        gain = s * (M @ s)
        wrong = gain > 0
        if not wrong.any():
            break
        score = np.where(wrong, gain, 0.0)
        # largest wrong neighbour of each point (a max over each csr row)
        nb = G.multiply(score[None, :]).tocsr()
        nb_max = np.zeros(len(s))
        has = np.diff(nb.indptr) > 0
        nb_max[has] = np.maximum.reduceat(nb.data, nb.indptr[:-1][has]) if nb.nnz else 0.0
        flip = wrong & (score > nb_max)
        if not flip.any():  # ties: flip the single most wrong point
            flip = np.zeros(len(s), dtype=bool)
            flip[int(np.argmax(score))] = True
        s[flip] *= -1.0
    return s


def outward_pieces(P: np.ndarray, N: np.ndarray, M: sp.csr_matrix, areas: np.ndarray) -> np.ndarray:
    """``N`` with each connected piece of ``M``'s graph turned so that it encloses a positive
    volume (``sum a_i n_i . (p_i - c) = 3 volume`` for outward normals, divergence theorem)."""
    from scipy.sparse.csgraph import connected_components

    N = N.copy()
    _, labels = connected_components(M, directed=False)
    for c in np.unique(labels):
        mem = labels == c
        centre = P[mem].mean(axis=0)
        if np.einsum("n,nd,nd->", areas[mem], N[mem], P[mem] - centre) < 0:
            N[mem] *= -1.0
    return N


def dipole_orient(P: np.ndarray, normals: np.ndarray, k: int = DIPOLE_NEIGHBOURS) -> np.ndarray:
    """``normals`` with signs that make the cloud's winding-number field increase inward everywhere
    (module docstring), each piece outward: a descent from ``normals``' own signs. The result does
    not depend on the points' order."""
    from .pointcloud import unit_normals

    P = np.asarray(P, dtype=np.float64)
    N = unit_normals(normals)
    a = point_areas(P)
    M = dipole_coupling(P, N, k, a)
    s = descend_signs(M, np.ones(len(P)))
    return outward_pieces(P, N * s[:, None], M, a)


#: Views of :func:`visibility_votes` (a Fibonacci sphere of directions).
VISIBILITY_VIEWS = 64


def visible_from(P: np.ndarray, camera: np.ndarray, flip_radius: float) -> np.ndarray:
    """Indices of the points of ``P`` visible from ``camera``: the hidden point removal of Katz,
    Tal & Basri ("Direct visibility of point sets", SIGGRAPH 2007). The points, seen from the
    camera, are flipped through a sphere of radius ``flip_radius`` (``p + 2 (R - |p|) p / |p|``);
    those on the convex hull of the flipped points and the camera are visible."""
    from scipy.spatial import ConvexHull, QhullError

    Q = np.asarray(P, dtype=np.float64) - camera
    r = np.maximum(np.linalg.norm(Q, axis=1, keepdims=True), 1e-300)
    flipped = Q + 2.0 * (flip_radius - r) * Q / r
    try:
        hull = ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    except QhullError:  # degenerate (flat or tiny) clouds: nothing decided from here
        return np.zeros(0, dtype=np.int64)
    v = hull.vertices
    return v[v < len(Q)].astype(np.int64)


def visibility_votes(P: np.ndarray, normals: np.ndarray, views: int = VISIBILITY_VIEWS) -> np.ndarray:
    """Per point, the sum over the views that see it of the sign of ``n . (camera - p)``: a normal
    seen from outside points at the camera. Cameras at 1.5 x the bounding radius around the
    centroid, spherical flipping at 100 x that radius (:func:`visible_from`)."""
    P = np.asarray(P, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    centre = P.mean(axis=0)
    radius = float(np.linalg.norm(P - centre, axis=1).max())
    golden = np.pi * (3.0 - np.sqrt(5.0))
    vote = np.zeros(len(P))
    for v in range(views):
        z = 1.0 - 2.0 * (v + 0.5) / views
        rho = np.sqrt(1.0 - z * z)
        camera = centre + 1.5 * radius * np.array([rho * np.cos(golden * v), rho * np.sin(golden * v), z])
        seen = visible_from(P, camera, 100.0 * radius)
        vote[seen] += np.sign(np.einsum("nd,nd->n", N[seen], camera - P[seen]))
    return vote


def orient_globally(P: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``normals`` (signs from a local method) re-signed globally: each point seen from outside
    (:func:`visibility_votes`) takes the sign the views vote for, the others keep theirs, then
    :func:`dipole_orient` makes the whole field consistent (where two parts touch, the points
    facing each other get opposite signs) and each piece outward."""
    N = np.asarray(normals, dtype=np.float64)
    vote = visibility_votes(P, N)
    return dipole_orient(P, N * np.where(vote < 0, -1.0, 1.0)[:, None])
