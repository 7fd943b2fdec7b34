"""Point clouds and robust Laplacians, as plain functions on arrays.

Conventions: ``P`` (or ``V``) is an ``(n, 3)`` float64 array of positions, ``F`` an ``(f, 3)``
integer array of triangles (absent for a point cloud), ``normals`` an ``(n, 3)`` array of unit
normals. Laplacians are returned as corrkit's ``(W, A)``: ``W`` the symmetric positive
semi-definite stiffness matrix (zero row sums), ``A`` the diagonal lumped mass; eigenpairs solve
``W phi = lambda A phi`` (see :func:`corrkit.geometry.cotan_laplacian`).

The robust Laplacians are those of Sharp & Crane, "A Laplacian for Nonmanifold Triangle Meshes"
(SGP 2020), from the ``robust-laplacian`` package: the intrinsic Delaunay Laplacian of the tufted
cover of a mesh, and of the union of local Delaunay triangulations of a point cloud's
neighbourhoods. Both are well defined on non-manifold, degenerate and face-less input. For point
clouds corrkit builds the latter on *surface neighbourhoods* (:func:`surface_neighbours`), which
leave out the shortcuts between body parts that touch, and orients estimated normals by the
outside of the closed surface (:func:`corrkit.orientation.exterior_votes`); docs/studies/point_clouds.md
has the measurements. Normal estimation and orientation live in :mod:`corrkit.orientation`;
its :func:`estimate_normals`, :func:`exterior_votes` and :func:`orient_normals` are importable from here
too (app/ and docs/point_clouds.md name them here).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .geodesics import HeatGeodesics
from .geometry import tangent_frames
from .orientation import estimate_normals, exterior_votes, orient_normals  # noqa: F401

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
#: the comparison on FAUST_r training pairs in docs/studies/point_clouds.md that sets it.
ROBUST_FOR_NONMANIFOLD = False
#: Largest angle (degrees) between a neighbour's direction and the tangent planes for it to count
#: as a surface neighbour (:func:`surface_neighbours`); chosen on FAUST_r training pairs (45 against
#: 30: 45.4 against 46.7 on 20 pairs, docs/studies/point_clouds.md).
MAX_TILT = 45.0
#: How a point cloud's Laplacian is built: ``surface`` (:func:`surface_point_cloud_laplacian`,
#: shortcut-free neighbourhoods) or ``package`` (:func:`point_cloud_laplacian`, all k nearest).
POINT_CLOUD_CONSTRUCTION = "surface"
#: When a point cloud's normals come with it (from its file), neighbours whose normals differ by
#: more than this (the smallest dot product kept) are not surface neighbours for the Laplacian:
#: two parts that touch face each other, so their normals are opposite. ``None``: no such filter.
#: Estimated normals use :data:`ESTIMATED_NORMAL_AGREEMENT` instead.
GIVEN_NORMAL_AGREEMENT: float | None = 0.0
#: How :func:`~corrkit.orientation.estimate_normals` settles the signs on a closed surface: ``global`` (the outside
#: vote, then :func:`corrkit.orientation.orient_globally`: visibility votes and the winding-number
#: dipole consistency) or ``outside`` (the outside vote alone, before). Chosen on FAUST_r training
#: shapes (docs/studies/point_clouds.md, "Globally consistent orientation").
NORMAL_ORIENTATION = "global"
#: The normal-agreement filter (as :data:`GIVEN_NORMAL_AGREEMENT`) for *estimated* normals, once
#: they are oriented globally (:data:`NORMAL_ORIENTATION`); ``None``: none. On 20 FAUST_r training
#: pairs it took vertex clouds from 42.3 to 37.4 (docs/studies/point_clouds.md); with the signs of the
#: outside vote alone it cut the surface apart.
ESTIMATED_NORMAL_AGREEMENT: float | None = 0.0
#: The agreement filter on estimated normals is dropped when it cuts off more than this share of
#: the points in scraps (:func:`agreement_cut_share`). On noisy clouds the estimated signs
#: flip in patches, and the filter cut 0.56-3.6 % of the points off, in up to 47 pieces (25 FAUST_r
#: training shapes resampled at sigma = 0.5 %); on their vertex clouds it cut off at most 3 single
#: points of 5,000 (0.06 %). 0.2 % lies between the two (docs/studies/point_clouds.md).
MAX_AGREEMENT_CUT = 0.002
#: A piece of a point cloud's graph with at least this share of the points is a part of the shape
#: (two parts that touch, parted by the filter), not a scrap cut off (:func:`agreement_cut_share`).
PART_FRACTION = 0.05
#: Given normals count as oriented unless more than this fraction of the points that the outside
#: vote decides (:func:`~corrkit.orientation.exterior_votes`) face the other way from the rest (random signs: about
#: half). Open surfaces, where the vote decides under a tenth of the points, always count.
UNORIENTED_FRACTION = 0.25
#: Where the agreement filter on *estimated* normals is in use (kept by the guard), each edge
#: ``(i, j)`` of the Laplacian is then weighted by ``max(n_i . n_j, 0) (1 - tilt^2)``
#: (:func:`agreement_weighted`): the edges across a contact, whose normals agree less and which
#: leave the tangent planes more, couple the parts less. FAUST_r vertex clouds, training: the six pairs
#: whose limbs touch 83.1 -> 58.5, 20 fresh pairs 43.0 -> 32.8; resampled clouds unchanged (the guard
#: drops the filter there) (docs/studies/pc13.md). ``False``: unweighted.
AGREEMENT_WEIGHTS = True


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


def unit_normals(normals: np.ndarray) -> np.ndarray:
    """``normals (n, 3)`` as float64 rows of unit length (zero rows stay zero); a new array."""
    N = np.array(normals, dtype=np.float64)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    return N


def surface_neighbours(P: np.ndarray, normals: np.ndarray, k: int,
                       max_tilt: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``k`` nearest points of every point and which of them lie along the surface.

    Returns ``(distances (n, k), indices (n, k), keep (n, k) bool)``. A neighbour ``j`` of ``i`` is
    kept when the direction ``p_j - p_i`` makes an angle of at most ``max_tilt`` degrees (default
    :data:`MAX_TILT`) with *both* tangent planes (of ``normals[i]`` and ``normals[j]``; the normals'
    signs do not matter). On a smooth, well sampled surface every near neighbour passes (a chord of
    length ``r`` on a sphere of radius ``R`` tilts by ``asin(r / 2R)``). Across two body parts
    that touch, the neighbour lies along the normal, and it is dropped: a *shortcut* of the plain
    k-nearest-neighbour graph. ``max_tilt >= 90`` keeps every neighbour. (Dropping neighbours
    whose oriented normals disagree lost on training: docs/studies/point_clouds.md.)
    """
    P = np.asarray(P, dtype=np.float64)
    dist, idx = knn(P, k)
    tilt = MAX_TILT if max_tilt is None else float(max_tilt)
    if tilt >= 90.0:
        return dist, idx, np.ones(idx.shape, dtype=bool)
    N = unit_normals(normals)
    E = (P[idx] - P[:, None, :]) / np.maximum(dist, 1e-300)[..., None]
    limit = np.sin(np.radians(tilt))
    keep = (np.abs(np.einsum("nkd,nd->nk", E, N)) <= limit) & (np.abs(np.einsum("nkd,nkd->nk", E, N[idx])) <= limit)
    return dist, idx, keep


def tangent_coordinates(P: np.ndarray, normals: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``(n, k, 2)``: neighbour ``idx[i, j]``'s offset from point ``i`` in ``i``'s tangent plane, in the
    frame :func:`corrkit.geometry.tangent_frames` gives ``normals[i]`` (the local Delaunay triangulations
    of the Laplacian and of :mod:`corrkit.local_triangles`)."""
    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64))
    D = P[idx] - P[:, None, :]
    return np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], axis=-1)


def surface_point_cloud_laplacian(P: np.ndarray, normals: np.ndarray, n_neighbors: int | None = None,
                                  max_tilt: float | None = None, mollify_factor: float = MOLLIFY_FACTOR,
                                  min_dot: float | None = None, max_cut: float | None = None,
                                  weights: bool = False) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The robust point-cloud Laplacian on shortcut-free neighbourhoods, ``(W, A)``.

    The construction of Sharp & Crane (2020, section 5.7), with one change: each point's local
    Delaunay triangulation (in its tangent plane) uses only the neighbours that
    :func:`surface_neighbours` keeps, so no triangle bridges two parts of the body that touch.
    The union of the points' one-ring triangles is a non-manifold triangle soup in which every
    triangle appears up to three times; its tufted intrinsic Delaunay Laplacian
    (``robust_laplacian.mesh_laplacian``) divided by 3 is ``(W, A)``, as in the package. With
    ``max_tilt >= 90`` this is the package's construction (up to the tangent planes, which here
    come from ``normals``). With ``min_dot``, neighbours whose normals have a smaller dot product
    are left out too, provided the ``normals`` are oriented (:data:`UNORIENTED_FRACTION`; if not,
    a :class:`~corrkit.errors.ShapeWarning` says so and they are kept). With ``max_cut`` too, they
    are kept when leaving them out would cut more than that share of the points off in scraps
    (:func:`agreement_cut_share`; the signs flip in patches on noisy clouds). With ``weights``, a
    Laplacian built with the filter has its edges weighted by :func:`agreement_weighted`.
    """
    W, A, filtered = _surface_laplacian_and_filter(P, normals, n_neighbors, max_tilt, mollify_factor, min_dot,
                                                   max_cut)
    return (agreement_weighted(W, P, normals), A) if weights and filtered else (W, A)


def _surface_laplacian_and_filter(P: np.ndarray, normals: np.ndarray, n_neighbors: int | None,
                                  max_tilt: float | None, mollify_factor: float, min_dot: float | None,
                                  max_cut: float | None) -> tuple[sp.csr_matrix, sp.csr_matrix, bool]:
    """:func:`surface_point_cloud_laplacian` without the weights, ``(W, A, filtered)``: ``filtered``
    tells whether the normal-agreement filter was kept (the weights apply only then)."""

    P = np.ascontiguousarray(P, dtype=np.float64)
    k = POINT_CLOUD_NEIGHBORS if n_neighbors is None else int(n_neighbors)
    _, idx, keep = surface_neighbours(P, normals, min(k, len(P) - 1), max_tilt)
    along_surface = keep.copy()
    filtered = False
    if min_dot is not None:
        N = unit_normals(normals)
        # Oriented normals point out of a closed surface everywhere (or in everywhere); random
        # signs point out at half of the points that the outside vote decides.
        vote = exterior_votes(P, N)
        decided = vote != 0
        mixed = min(np.mean(vote[decided] > 0), np.mean(vote[decided] < 0)) if decided.sum() > 0.1 * len(P) else 0.0
        if mixed <= UNORIENTED_FRACTION:
            keep &= np.einsum("nd,nkd->nk", N, N[idx]) >= float(min_dot)
            filtered = True
        else:
            import warnings

            from .errors import ShapeWarning

            warnings.warn(ShapeWarning(
                f"the point cloud's normals are not consistently oriented ({100 * mixed:.0f} % of the points "
                "face the other way), so they are not used to part touching surfaces"), stacklevel=2)
    uv = tangent_coordinates(P, normals, idx)
    W, A = _one_ring_laplacian(P, idx, uv, keep, mollify_factor)
    if max_cut is not None and not (keep == along_surface).all() and _piece_sizes(W).size > 1:
        plain = _one_ring_laplacian(P, idx, uv, along_surface, mollify_factor)
        if agreement_cut_share(W, plain[0]) > max_cut:
            return (*plain, False)
    return W, A, filtered


def agreement_weighted(W: sp.spmatrix, P: np.ndarray, normals: np.ndarray) -> sp.csr_matrix:
    """``W`` with each off-diagonal entry ``(i, j)`` times ``max(n_i . n_j, 0) (1 - t^2)``, ``t`` the
    larger sine of the edge's direction against the two tangent planes; the diagonal changes by what
    its row's entries lose. Applied after the one rings are built, so no neighbour replaces a
    weakened one (cutting a share of the shortcuts before the one rings were built did nothing:
    docs/studies/pcpair10.md). It also reaches edges the agreement filter cannot see: a third point's
    one ring joins two of its neighbours whatever their normals (about 1 % of a FAUST_r vertex cloud's
    edges have normals over 90 degrees apart and get 0; docs/studies/pc13.md)."""
    C = sp.coo_matrix(W)
    off = C.row != C.col
    r, c = C.row[off], C.col[off]
    N = unit_normals(normals)
    E = P[c] - P[r]
    E /= np.maximum(np.linalg.norm(E, axis=1, keepdims=True), 1e-300)
    tilt = np.maximum(np.abs(np.einsum("nd,nd->n", E, N[r])), np.abs(np.einsum("nd,nd->n", E, N[c])))
    factor = np.maximum(np.einsum("nd,nd->n", N[r], N[c]), 0.0) * (1.0 - tilt ** 2)
    change = sp.csr_matrix((C.data[off] * (factor - 1.0), (r, c)), shape=W.shape)
    return (sp.csr_matrix(W) + change - sp.diags(np.asarray(change.sum(axis=1)).ravel())).tocsr()


def _one_ring_laplacian(P: np.ndarray, idx: np.ndarray, uv: np.ndarray, keep: np.ndarray,
                        mollify_factor: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """:func:`surface_point_cloud_laplacian`'s ``(W, A)`` from the kept neighbours ``idx[keep]``
    and their tangent-plane coordinates ``uv`` ``(n, k, 2)``."""
    from .local_delaunay import local_delaunay_faces

    # All points' local triangulations at once (corrkit.local_delaunay; a loop of one Qhull call
    # per point gave the same matrix at about 10x the time).
    rows, a, b = local_delaunay_faces(uv, keep)
    if not len(rows):
        from .errors import ShapeError

        raise ShapeError("the point cloud has no surface neighbourhoods: its points lie on a line (or a few "
                         "points)", fix="Match a cloud that samples a surface, with thousands of points.")
    faces = np.stack([rows, idx[rows, a], idx[rows, b]], axis=1)
    L, M = _robust().mesh_laplacian(P, np.ascontiguousarray(faces, dtype=np.int64), float(mollify_factor))
    return _as_corrkit(L / 3.0, M / 3.0)


def shape_point_cloud_laplacian(P: np.ndarray, normals: np.ndarray,
                                given_normals: bool = False) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The Laplacian a point-cloud :class:`~corrkit.shape.Shape` matches with, ``(W, A)``: the first two
    of :func:`shape_point_cloud_laplacians`."""
    W, A, _ = shape_point_cloud_laplacians(P, normals, given_normals)
    return W, A


def shape_point_cloud_laplacians(P: np.ndarray, normals: np.ndarray,
                                 given_normals: bool = False) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """The Laplacians of a point-cloud :class:`~corrkit.shape.Shape`, ``(W, A, W_measure)``.

    ``(W, A)`` is what the matching uses: :func:`surface_point_cloud_laplacian` when
    :data:`POINT_CLOUD_CONSTRUCTION` is ``surface`` (with the normal-agreement filter
    :data:`GIVEN_NORMAL_AGREEMENT` when ``given_normals``: the normals came with the cloud; else
    :data:`ESTIMATED_NORMAL_AGREEMENT`, dropped where it would cut off over
    :data:`MAX_AGREEMENT_CUT`, and the :data:`AGREEMENT_WEIGHTS`), else the package's
    :func:`point_cloud_laplacian`. ``W_measure`` is ``W`` without the agreement weights: they weaken
    edges across contacts, which helps the matching but lengthens heat-method geodesics (relative
    error against mesh geodesics 0.03-0.17 -> 0.14-0.50 on 15 FAUST_r training shapes,
    docs/studies/pc13.md), so reported distances and errors are measured on ``W_measure``.
    """
    if POINT_CLOUD_CONSTRUCTION != "surface":
        W, A = point_cloud_laplacian(P)
        return W, A, W
    if given_normals:
        W, A = surface_point_cloud_laplacian(P, normals, min_dot=GIVEN_NORMAL_AGREEMENT)
        return W, A, W
    W, A, filtered = _surface_laplacian_and_filter(P, normals, None, None, MOLLIFY_FACTOR,
                                                   ESTIMATED_NORMAL_AGREEMENT, MAX_AGREEMENT_CUT)
    return (agreement_weighted(W, P, normals) if AGREEMENT_WEIGHTS and filtered else W), A, W


def _piece_sizes(W: sp.spmatrix) -> np.ndarray:
    """Sizes of the connected pieces of the graph of ``W``'s off-diagonal entries, largest first."""
    from scipy.sparse.csgraph import connected_components

    labels = connected_components(W != 0, directed=False)[1]
    return np.sort(np.bincount(labels))[::-1]


def agreement_cut_share(W_filtered: sp.spmatrix, W_plain: sp.spmatrix) -> float:
    """Share of the points that a normal-agreement filter cuts off in scraps: in pieces under
    :data:`PART_FRACTION` of the points, beyond those the unfiltered graph has. Parting two large
    pieces (two parts that touch, the filter's purpose) cuts nothing off."""
    def in_scraps(W: sp.spmatrix) -> float:
        sizes = _piece_sizes(W)
        return float(sizes[sizes < PART_FRACTION * sizes.sum()].sum()) / float(sizes.sum())

    return max(in_scraps(W_filtered) - in_scraps(W_plain), 0.0)


def point_cloud_laplacian_tag(given_normals: np.ndarray | None = None, normal_neighbours: int = 12) -> str:
    """The part of a point cloud's cache key that names its Laplacian's construction, and the
    normals that came with the cloud or the PCA neighbours of the estimated ones (they set its tangent
    planes; ``normal_neighbours`` 12, the default of :func:`corrkit.orientation.estimate_normals`, adds
    nothing, so the keys of earlier versions stay valid)."""
    if POINT_CLOUD_CONSTRUCTION != "surface":
        return f"robust-pc{POINT_CLOUD_NEIGHBORS}"
    tag = f"robust-pc{POINT_CLOUD_NEIGHBORS}-tilt{MAX_TILT:g}-{NORMAL_ORIENTATION}"
    if given_normals is None and ESTIMATED_NORMAL_AGREEMENT is not None:
        tag += f"-agree{ESTIMATED_NORMAL_AGREEMENT}-cut{MAX_AGREEMENT_CUT:g}" + ("-w" if AGREEMENT_WEIGHTS else "")
    if given_normals is None and int(normal_neighbours) != 12:
        tag += f"-pca{int(normal_neighbours)}"
    if given_normals is not None:
        import hashlib

        digest = hashlib.sha1(np.ascontiguousarray(given_normals, dtype=np.float64).tobytes()).hexdigest()[:12]
        tag += f"-given{GIVEN_NORMAL_AGREEMENT}-{digest}"
    return tag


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
# Neighbourhoods, spacing, tangent gradients, boundaries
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


def tangent_gradient(P: np.ndarray, normals: np.ndarray, k: int = 12,
                     max_tilt: float | None = None) -> sp.csr_matrix:
    """Least-squares gradient of point-sampled functions in each point's tangent plane, ``(3 n, n)``.

    For point ``i``, the gradient ``g`` (in the plane orthogonal to ``normals[i]``) minimises
    ``sum_j w_ij (f_j - f_i - g . (p_j - p_i))^2`` over its ``k`` nearest points, with Gaussian
    weights ``w_ij = exp(-(d_ij / dbar_i)^2)``. Row block ``3 i + c`` holds component ``c``, like
    :func:`corrkit.geometry.gradient_operator` per face. Exact for linear functions of the tangent
    coordinates. Neighbours that :func:`surface_neighbours` drops at ``max_tilt`` (default
    :data:`MAX_TILT`; ``90``: none) get no weight, unless fewer than two would remain.
    """
    P = np.asarray(P, dtype=np.float64)
    n = len(P)
    dist, idx, keep = surface_neighbours(P, normals, k, max_tilt)
    keep[keep.sum(axis=1) < 2] = True  # too few surface neighbours: a rough gradient beats none
    k = idx.shape[1]
    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64))
    D = P[idx] - P[:, None, :]  # (n, k, 3)
    U = np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], axis=-1)  # (n, k, 2)
    w = np.exp(-(dist / np.maximum(dist.mean(axis=1, keepdims=True), 1e-300)) ** 2) * keep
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

    As :class:`corrkit.geodesics.HeatGeodesics`, with the point cloud's robust Laplacian ``(W, A)``
    for the heat and Poisson steps and :func:`tangent_gradient` (over surface neighbours only,
    ``max_tilt``) for the gradient; the divergence is
    its adjoint weighted by the point areas. The heat time is ``t_factor * h^2`` with ``h`` the
    :func:`mean_spacing`. Components are those of ``W``'s graph. On a sphere sampled at 5000 points
    the mean relative error against great-circle distances is about 3 % (tests/test_pointcloud.py).
    """

    def __init__(self, P: np.ndarray, normals: np.ndarray, W: sp.spmatrix, A: sp.spmatrix,
                 t_factor: float = 1.0, k: int = 12, max_tilt: float | None = None):
        from scipy.sparse.csgraph import connected_components

        self.V = np.asarray(P, dtype=np.float64)
        self.F = np.zeros((0, 3), dtype=np.int64)
        self.n = len(self.V)
        W = sp.csr_matrix(W)
        mass = np.asarray(A.diagonal() if sp.issparse(A) else A, dtype=np.float64).ravel()
        self.face_area = mass
        self._factorise(W, mass, tangent_gradient(self.V, normals, k, max_tilt), mass,
                        float(t_factor) * mean_spacing(self.V) ** 2)
        self._interior = None
        self._pin_components(W, connected_components(W, directed=False)[1])
