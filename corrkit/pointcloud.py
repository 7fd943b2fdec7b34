"""Point clouds and robust Laplacians, as plain functions on arrays.

Conventions: ``P`` (or ``V``) is an ``(n, 3)`` float64 array of positions, ``F`` an ``(f, 3)``
integer array of triangles (absent for a point cloud), ``normals`` an ``(n, 3)`` array of unit
normals. Laplacians are returned as corrkit's ``(W, A)``: ``W`` the symmetric positive
semi-definite stiffness matrix (zero row sums), ``A`` the diagonal lumped mass; eigenpairs solve
``W phi = lambda A phi`` (see :func:`corrkit.geometry.cotan_laplacian`).

The robust Laplacians are those of Sharp & Crane, "A Laplacian for Nonmanifold Triangle Meshes"
(SGP 2020), from the ``robust-laplacian`` package: the intrinsic Delaunay Laplacian of the tufted
cover of a mesh, and of the union of local Delaunay triangulations of a point cloud's
neighbourhoods. Both are well defined on non-manifold, degenerate and face-less input.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .evaluation import HeatGeodesics
from .geometry import tangent_frames

#: Laplacian choices of a :class:`~corrkit.shape.Shape`: ``cotan`` (meshes only), ``robust``
#: (Sharp & Crane 2020; meshes and point clouds) and ``auto`` (see :func:`resolve_laplacian`).
LAPLACIANS = ("auto", "cotan", "robust")
#: Neighbours of the point-cloud Laplacian's local triangulations (the package's default; 10 gave
#: half the true area on a sphere, 30 gives it within 0.2 %).
POINT_CLOUD_NEIGHBORS = 30
#: Intrinsic mollification (relative to the mean edge length) that keeps degenerate triangles
#: usable (the package's default).
MOLLIFY_FACTOR = 1e-5
#: ``auto`` picks the robust Laplacian for meshes with non-manifold edges when this is True. It is
#: the comparison on FAUST_r training pairs in docs/point_clouds.md that sets it.
ROBUST_FOR_NONMANIFOLD = False


def _robust():
    try:
        import robust_laplacian
    except ImportError:  # pragma: no cover - a core dependency
        from .errors import ShapeError

        raise ShapeError("the robust Laplacian needs the 'robust-laplacian' package",
                         fix="Install it: pip install robust-laplacian.") from None
    return robust_laplacian


def _as_corrkit(L: sp.spmatrix, M: sp.spmatrix) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    W = sp.csr_matrix(L, dtype=np.float64)
    W.sum_duplicates()
    W = ((W + W.T) * 0.5).tocsr()  # symmetric to rounding already; exactly symmetric for the solvers
    mass = np.asarray(M.diagonal(), dtype=np.float64).copy()
    tiny = ~(mass > 0)
    if tiny.any():  # isolated points: keep the mass matrix positive definite
        mass[tiny] = max(float(mass[~tiny].mean()) if (~tiny).any() else 1.0, 1e-12) * 1e-8
    return W, sp.diags(mass).tocsr()


def robust_mesh_laplacian(V: np.ndarray, F: np.ndarray,
                          mollify_factor: float = MOLLIFY_FACTOR) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Robust (tufted intrinsic Delaunay) Laplacian of a triangle mesh, ``(W, A)``.

    On a manifold mesh with Delaunay triangles it equals the cotangent Laplacian; on non-manifold
    or badly shaped meshes it stays positive semi-definite with non-negative weights (Sharp &
    Crane 2020). ``A`` sums to the surface area.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    L, M = _robust().mesh_laplacian(V, F, float(mollify_factor))
    return _as_corrkit(L, M)


def point_cloud_laplacian(P: np.ndarray, n_neighbors: int = POINT_CLOUD_NEIGHBORS,
                          mollify_factor: float = MOLLIFY_FACTOR) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Robust Laplacian of a point cloud, ``(W, A)`` (Sharp & Crane 2020, section 5.7).

    Built from a local Delaunay triangulation of each point's ``n_neighbors`` nearest points,
    assembled as a tufted cover. ``A`` approximates the areas around the points (sum: the surface
    area, within 0.2 % on a uniformly sampled sphere at 5000 points).
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    L, M = _robust().point_cloud_laplacian(P, float(mollify_factor), int(min(n_neighbors, len(P) - 1)))
    return _as_corrkit(L, M)


def resolve_laplacian(kind: str, is_point_cloud: bool, nonmanifold_edges: int = 0) -> str:
    """The Laplacian a shape uses: ``cotan`` or ``robust``.

    ``auto``: ``robust`` for point clouds, and for meshes with non-manifold edges when
    :data:`ROBUST_FOR_NONMANIFOLD` (set by the training comparison), else ``cotan``. A point cloud
    has no cotangent Laplacian, so ``cotan`` on one is an error.
    """
    from .errors import ShapeError

    if kind not in LAPLACIANS:
        raise ShapeError(f"unknown Laplacian {kind!r}", fix=f"Choose one of {', '.join(LAPLACIANS)}.")
    if is_point_cloud:
        if kind == "cotan":
            raise ShapeError("a point cloud has no cotangent Laplacian (it has no triangles)",
                             fix="Use laplacian='robust' (or 'auto').")
        return "robust"
    if kind == "auto":
        return "robust" if (nonmanifold_edges and ROBUST_FOR_NONMANIFOLD) else "cotan"
    return kind


# ---------------------------------------------------------------------------------------------
# Neighbourhoods, spacing, normals
# ---------------------------------------------------------------------------------------------


def knn(P: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest other points of every point: ``(distances (n, k), indices (n, k))``, sorted."""
    from scipy.spatial import cKDTree

    P = np.asarray(P, dtype=np.float64)
    k = int(min(k, len(P) - 1))
    d, idx = cKDTree(P).query(P, k + 1)
    return d[:, 1:], idx[:, 1:]


def mean_spacing(P: np.ndarray, k: int = 6) -> float:
    """Mean distance from a point to its ``k`` nearest points.

    The point-cloud counterpart of a mesh's mean edge length: on a regular triangulation a vertex
    has six neighbours at one edge length.
    """
    return float(knn(P, k)[0].mean())


def estimate_normals(P: np.ndarray, k: int = 12) -> np.ndarray:
    """Unit normals by PCA of each point's ``k`` nearest neighbours, oriented consistently.

    The normal is the direction of least variance of the neighbourhood. Signs are propagated
    along a minimum spanning tree of the neighbourhood graph weighted by ``1 - |n_i . n_j|`` (Hoppe
    et al. 1992), then each connected piece is turned outward (positive mean ``n . (p - centroid)``).
    Returns ``(n, 3)``.
    """
    P = np.asarray(P, dtype=np.float64)
    _, idx = knn(P, k)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1)
    X = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", X, X)
    normals = np.linalg.eigh(cov)[1][:, :, 0]
    return orient_normals(P, normals, idx)


def orient_normals(P: np.ndarray, normals: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """``normals`` with signs made consistent over the graph ``neighbours (n, k)`` and outward (see
    :func:`estimate_normals`)."""
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

    N = np.array(normals, dtype=np.float64)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    n, k = neighbours.shape
    rows = np.repeat(np.arange(n), k)
    cols = neighbours.ravel()
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", N[rows], N[cols])) + 1e-9
    G = sp.coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    tree = minimum_spanning_tree(G)
    tree = (tree + tree.T).tocsr()
    n_comp, labels = connected_components(tree, directed=False)
    flip = np.zeros(n, dtype=bool)
    for c in range(n_comp):
        members = np.flatnonzero(labels == c)
        order, pred = breadth_first_order(tree, int(members[0]), directed=False, return_predecessors=True)
        for i in order[1:]:  # parents come before children in breadth-first order
            parent = pred[i]
            aligned = float(N[i] @ N[parent]) * (-1.0 if flip[parent] else 1.0)
            flip[i] = aligned < 0
    N[flip] *= -1.0
    for c in range(n_comp):
        members = labels == c
        centre = P[members].mean(axis=0)
        if np.einsum("ij,ij->", N[members], P[members] - centre) < 0:
            N[members] *= -1.0
    return N


def tangent_gradient(P: np.ndarray, normals: np.ndarray, k: int = 12) -> sp.csr_matrix:
    """Least-squares gradient of point-sampled functions in each point's tangent plane, ``(3 n, n)``.

    For point ``i``, the gradient ``g`` (in the plane orthogonal to ``normals[i]``) minimises
    ``sum_j w_ij (f_j - f_i - g . (p_j - p_i))^2`` over its ``k`` nearest points, with Gaussian
    weights ``w_ij = exp(-(d_ij / dbar_i)^2)``. Row block ``3 i + c`` holds component ``c``, like
    :func:`corrkit.geometry.gradient_operator` per face. Exact for linear functions of the tangent
    coordinates.
    """
    P = np.asarray(P, dtype=np.float64)
    n = len(P)
    dist, idx = knn(P, k)
    k = idx.shape[1]
    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64))
    D = P[idx] - P[:, None, :]  # (n, k, 3)
    U = np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], axis=-1)  # (n, k, 2)
    w = np.exp(-(dist / np.maximum(dist.mean(axis=1, keepdims=True), 1e-300)) ** 2)
    UW = U * w[..., None]
    normal_eq = np.einsum("nki,nkj->nij", UW, U)
    normal_eq += 1e-12 * np.trace(normal_eq, axis1=1, axis2=2)[:, None, None] * np.eye(2)
    coef = np.linalg.solve(normal_eq, UW.transpose(0, 2, 1))  # (n, 2, k): g = coef @ (f_nb - f_i)
    G3 = t1[:, :, None] * coef[:, 0][:, None, :] + t2[:, :, None] * coef[:, 1][:, None, :]  # (n, 3, k)
    rows = np.broadcast_to((3 * np.arange(n)[:, None] + np.arange(3))[:, :, None], (n, 3, k))
    cols = np.broadcast_to(idx[:, None, :], (n, 3, k))
    neighbours = sp.csr_matrix((G3.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, n))
    own = sp.csr_matrix((-G3.sum(axis=2).ravel(), (np.arange(3 * n), np.repeat(np.arange(n), 3))), shape=(3 * n, n))
    return (neighbours + own).tocsr()


def boundary_points(P: np.ndarray, normals: np.ndarray, k: int = 12, gap: float = 0.5 * np.pi) -> np.ndarray:
    """Points on the boundary of a sampled surface, ``(n,)`` bool.

    A point is on the boundary when its ``k`` nearest points, seen in its tangent plane, leave an
    angular gap wider than ``gap`` (an interior point is surrounded on all sides).
    """
    P = np.asarray(P, dtype=np.float64)
    _, idx = knn(P, k)
    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64))
    D = P[idx] - P[:, None, :]
    angle = np.sort(np.arctan2(np.einsum("nkd,nd->nk", D, t2), np.einsum("nkd,nd->nk", D, t1)), axis=1)
    gaps = np.diff(np.concatenate([angle, angle[:, :1] + 2 * np.pi], axis=1), axis=1)
    return gaps.max(axis=1) > gap


def graph_components(P: np.ndarray, k: int = 8, reach: float = 3.0) -> np.ndarray:
    """Component label of every point in the graph of its ``k`` nearest points within a radius.

    The radius is ``reach`` times the median distance to the ``k``-th nearest point, so a cluster
    of stray points beyond it (scanner debris) forms its own component while the gaps of a noisy
    but continuous sampling do not. Returns ``(n,)`` labels ``0..c-1``.
    """
    from scipy.sparse.csgraph import connected_components

    dist, idx = knn(P, k)
    radius = reach * float(np.median(dist[:, -1]))
    keep = dist <= radius
    rows = np.repeat(np.arange(len(P)), idx.shape[1])[keep.ravel()]
    G = sp.coo_matrix((np.ones(len(rows)), (rows, idx.ravel()[keep.ravel()])), shape=(len(P), len(P)))
    return connected_components(G, directed=False)[1]


# ---------------------------------------------------------------------------------------------
# Geodesic distances
# ---------------------------------------------------------------------------------------------


class PointCloudGeodesics(HeatGeodesics):
    """The heat method (Crane et al. 2013) on a point cloud.

    As :class:`corrkit.evaluation.HeatGeodesics`, with the point cloud's robust Laplacian ``(W, A)``
    for the heat and Poisson steps and :func:`tangent_gradient` for the gradient; the divergence is
    its adjoint weighted by the point areas. The heat time is ``t_factor * h^2`` with ``h`` the
    :func:`mean_spacing`. Components are those of ``W``'s graph. On a sphere sampled at 5000 points
    the mean relative error against great-circle distances is about 3 % (tests/test_pointcloud.py).
    """

    def __init__(self, P: np.ndarray, normals: np.ndarray, W: sp.spmatrix, A: sp.spmatrix,
                 t_factor: float = 1.0, k: int = 12):
        from scipy.sparse.csgraph import connected_components

        self.V = np.asarray(P, dtype=np.float64)
        self.F = np.zeros((0, 3), dtype=np.int64)
        self.n = len(self.V)
        W = sp.csr_matrix(W)
        mass = np.asarray(A.diagonal() if sp.issparse(A) else A, dtype=np.float64).ravel()
        self.face_area = mass
        self._factorise(W, mass, tangent_gradient(self.V, normals, k), mass,
                        float(t_factor) * mean_spacing(self.V) ** 2)
        self._interior = None
        self._pin_components(W, connected_components(W, directed=False)[1])
