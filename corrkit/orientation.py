"""A point cloud's normals: estimated by PCA, their signs set locally, then made globally consistent.

:func:`estimate_normals` is the whole chain. Locally, the signs follow a spanning tree of the
neighbourhood graph (:func:`orient_normals`, Hoppe et al. 1992), then the outside of the closed
surface where there is one (:func:`exterior_votes`). Globally (:func:`orient_globally`), the
signs come from the winding-number field:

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

#: The outside decides the normals' signs only when it decides them for at least this fraction
#: of the points (a closed surface; FAUST_r's vertex clouds: about 0.8; an open strip: 0.03).
CLOSED_FRACTION = 0.5
#: Neighbours whose dipole coupling is kept (the near field).
DIPOLE_NEIGHBOURS = 30


# ---------------------------------------------------------------------------------------------
# Local signs: PCA normals, a spanning tree, the outside
# ---------------------------------------------------------------------------------------------


#: The noise gate of :func:`estimate_normals` (``k`` None): a cloud whose :func:`local_fit_noise` is at most this is
#: *clean* and gets the PCA of :data:`CLEAN_NEIGHBOURS`, else :data:`NOISY_NEIGHBOURS`. The ratio is
#: 0.091-0.109 on FAUST_r's 80 training vertex clouds, 0.05 on noise-free random samples and 0.20 at
#: noise 0.5 % of sqrt(area) (benchmarks/point_cloud_noise_robust_orientation.py).
NOISE_GATE = 0.15
#: PCA neighbours on a clean cloud: about a vertex cloud's one ring, so its normals come within a
#: median 1.4-2.9 degrees of the mesh's (12: 6.2-7.1; docs/studies/pc15.md).
CLEAN_NEIGHBOURS = 6
#: PCA neighbours on a noisy cloud: 6 points average noise of a third of the spacing too little.
NOISY_NEIGHBOURS = 12


def _pca(P: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(idx (n, k), unit directions of least variance (n, 3), rms distance to the fitted plane (n,))``
    of each point and its ``k`` nearest."""
    from .pointcloud import knn

    _, idx = knn(P, k)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1)
    X = nb - nb.mean(axis=1, keepdims=True)
    w, v = np.linalg.eigh(np.einsum("nki,nkj->nij", X, X))
    return idx, v[:, :, 0], np.sqrt(np.maximum(w[:, 0], 0.0) / nb.shape[1])


def local_fit_noise(P: np.ndarray) -> float:
    """The median rms residual of the PCA planes of each point and its :data:`CLEAN_NEIGHBOURS` nearest,
    over the mean point spacing (:func:`corrkit.pointcloud.mean_spacing`): it grows with the noise over
    the spacing; curvature alone leaves little (5000 random points of a sphere: 0.015). No ground truth."""
    P = np.asarray(P, dtype=np.float64)
    return _fit_noise(P, _pca(P, CLEAN_NEIGHBOURS)[2])


def gate_neighbours(P: np.ndarray) -> int:
    """The PCA neighbours the noise gate gives the cloud ``P (n, 3)``: :data:`CLEAN_NEIGHBOURS` when
    :func:`local_fit_noise` is at most :data:`NOISE_GATE`, else :data:`NOISY_NEIGHBOURS`."""
    return CLEAN_NEIGHBOURS if local_fit_noise(P) <= NOISE_GATE else NOISY_NEIGHBOURS


def _fit_noise(P: np.ndarray, residual: np.ndarray) -> float:
    """:func:`local_fit_noise` from the residuals ``(n,)`` of :func:`_pca` at :data:`CLEAN_NEIGHBOURS`."""
    from .pointcloud import mean_spacing

    return float(np.median(residual) / mean_spacing(P))


def estimate_normals(P: np.ndarray, k: int | None = 12) -> np.ndarray:
    """Unit normals by PCA of each point and its ``k`` nearest neighbours, oriented consistently.

    ``k`` None: the noise gate chooses it from the cloud (:data:`CLEAN_NEIGHBOURS` when
    :func:`local_fit_noise` is at most :data:`NOISE_GATE`, else :data:`NOISY_NEIGHBOURS`; the same
    normals as ``estimate_normals(P, gate_neighbours(P))``). Not the default: alone it lost on training
    vertex clouds (two whole-body flips); the matching uses it through :mod:`corrkit.cloud_normals`, which
    matches with it *and* with 12 and keeps the map of higher confidence (docs/studies/cloud16.md).
    The normal is the direction of least variance of the neighbourhood. Signs are propagated
    along a minimum spanning tree of the neighbourhood graph weighted by ``1 - |n_i . n_j|`` (Hoppe
    et al. 1992), then each connected piece is turned outward (positive mean ``n . (p - centroid)``).
    Signs are propagated between surface neighbours (:func:`corrkit.pointcloud.surface_neighbours`) wherever the
    tree can. On a closed surface the outside (:func:`exterior_votes`) then decides the signs, and
    with :data:`corrkit.pointcloud.NORMAL_ORIENTATION` ``global`` (the default) visibility votes and the winding-number
    consistency make them globally consistent (:func:`orient_globally`).
    Returns ``(n, 3)``.
    """
    P = np.asarray(P, dtype=np.float64)
    if k is None:
        idx, normals, residual = _pca(P, CLEAN_NEIGHBOURS)
        if _fit_noise(P, residual) <= NOISE_GATE:
            return signed_normals(P, normals, idx, CLEAN_NEIGHBOURS)
        k = NOISY_NEIGHBOURS
    idx, normals, _ = _pca(P, k)
    return signed_normals(P, normals, idx, k)


def signed_normals(P: np.ndarray, directions: np.ndarray, idx: np.ndarray, k: int = 12) -> np.ndarray:
    """Unit normal ``directions (n, 3)`` (of either sign) signed as :func:`estimate_normals` signs its PCA
    directions: over the surface neighbours of the ``k`` nearest neighbours ``idx (n, k)``, then by the
    outside where the surface is closed, then globally (:data:`corrkit.pointcloud.NORMAL_ORIENTATION`)."""
    from . import pointcloud  # read at call time: NORMAL_ORIENTATION also names the Laplacian's cache key
    from .pointcloud import surface_neighbours

    # Orient over surface neighbours only: across two touching parts the unoriented normals are
    # parallel, so the spanning tree would happily cross there and flip one part.
    # Other neighbours stay in the graph at a high cost, so that it stays connected.
    _, _, keep = surface_neighbours(P, directions, k)
    N = orient_normals(P, directions, idx, penalty=np.where(keep, 0.0, 10.0))
    # A spanning tree still crosses where two parts touch (about 5-12 % of FAUST_r's vertex
    # clouds came out flipped, measured against the meshes' normals). Where the sampled surface
    # is closed, the outside decides the sign instead.
    vote = exterior_votes(P, N)
    if np.mean(vote != 0) < CLOSED_FRACTION:  # an open surface: "outside" is everywhere, the tree's signs stay
        return N
    same = np.sign(np.einsum("nd,nkd->nk", N, N[idx])) * keep  # +1: neighbour's sign agrees
    for _ in range(3):  # majority over surface neighbours: isolated wrong votes lose
        vote = np.sign(vote + (same * vote[idx]).sum(axis=1))
    for _ in range(50):  # undecided points follow their decided surface neighbours
        undecided = vote == 0
        if not undecided.any():
            break
        new = np.sign((same * vote[idx]).sum(axis=1))
        if not (new[undecided] != 0).any():
            break
        vote[undecided] = new[undecided]
    vote[vote == 0] = 1.0  # no closed surface around them: the tree's sign stays
    N = N * vote[:, None]
    if pointcloud.NORMAL_ORIENTATION == "global":  # where parts touch, the local signs above still flip
        N = orient_globally(P, N)
    return N


def orient_normals(P: np.ndarray, normals: np.ndarray, neighbours: np.ndarray,
                   penalty: np.ndarray | None = None) -> np.ndarray:
    """``normals`` with signs made consistent over the graph ``neighbours (n, k)`` and outward (see
    :func:`estimate_normals`). ``penalty (n, k)`` is added to the edges' costs (none: 0)."""
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

    from .pointcloud import unit_normals

    N = unit_normals(normals)
    n, k = neighbours.shape
    rows = np.repeat(np.arange(n), k)
    cols = neighbours.ravel()
    extra = np.zeros(n * k) if penalty is None else np.asarray(penalty, dtype=np.float64).ravel()
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", N[rows], N[cols])) + 1e-9 + extra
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


def exterior_votes(P: np.ndarray, normals: np.ndarray, reach: tuple[float, ...] = (3.0, 4.0)) -> np.ndarray:
    """Per point, ``+1`` if its normal points out of the sampled closed surface, ``-1`` if in, ``0``
    if undecided.

    The points are voxelised at the :func:`corrkit.pointcloud.mean_spacing` ``h``, dilated by two voxels (closing the
    gaps between samples), and the empty voxels connected to the grid's border are the outside.
    A point votes ``+1`` when ``p + r h n`` is outside and ``p - r h n`` is not, for one of the
    distances ``r`` in ``reach`` (the first that decides), and ``-1`` the other way round. Open
    surfaces, parts thinner than the probes and the gap where two parts touch stay undecided.
    """
    from scipy import ndimage

    from .pointcloud import mean_spacing

    P = np.asarray(P, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    h = mean_spacing(P)
    pad = (max(reach) + 3.0) * h
    lo = P.min(axis=0) - pad
    dims = np.ceil((P.max(axis=0) + pad - lo) / h).astype(np.int64) + 1
    if np.prod(dims) > 64_000_000:  # very fine or very spread clouds: no vote rather than no memory
        return np.zeros(len(P))
    occupied = np.zeros(tuple(dims), dtype=bool)
    occupied[tuple(np.floor((P - lo) / h).astype(np.int64).T)] = True
    occupied = ndimage.binary_dilation(occupied, iterations=2)
    labels, _ = ndimage.label(~occupied)
    outside = labels == labels[0, 0, 0]

    def is_outside(Q: np.ndarray) -> np.ndarray:
        ijk = np.clip(np.floor((Q - lo) / h).astype(np.int64), 0, dims - 1)
        return outside[tuple(ijk.T)]

    vote = np.zeros(len(P))
    for r in reach:
        fwd, back = is_outside(P + r * h * N), is_outside(P - r * h * N)
        decided = (vote == 0) & (fwd != back)
        vote[decided] = np.where(fwd[decided], 1.0, -1.0)
    return vote


# ---------------------------------------------------------------------------------------------
# Global signs: visibility and the winding-number dipoles
# ---------------------------------------------------------------------------------------------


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
