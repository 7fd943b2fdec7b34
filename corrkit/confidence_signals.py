"""The per-vertex signals of :mod:`corrkit.confidence`: each grows where a map is wrong.

Conventions (:mod:`corrkit.maps`): M = source, N = target, ``p2p[j]`` the source vertex of target
vertex j, ``C (k_N, k_M) = Phi_N^+ Pi Phi_M``. All lengths are in units of sqrt(area) of the shape
they are measured on, so every signal is invariant to scaling either mesh.

The signals (gathered by :func:`corrkit.confidence.confidence_features`), each a non-negative number per
target vertex that grows where the map is wrong:

- ``distortion``: metric distortion against anchors ``a`` (farthest-point samples of the target,
  and the landmarks): ``max_a |d_N(j, a) - d_M(p2p[j], p2p[a])| / (0.01 + d_N(j, a))``, the largest
  relative change of j's geodesic distances to the anchors. Near anchors it measures the local
  distortion; far ones catch a misplaced region even where the map is locally smooth (an arm
  mapped onto the other arm). Only trusted anchors count (:data:`TRUST_FACTOR`): a misplaced
  anchor would make every vertex look distorted;
- ``residual``: how badly the functional map ``C`` predicts j's match, ``|Phi_N(j) C - Phi_M(p2p[j])|
  / |Phi_M(p2p[j])|`` (spectral coefficients of the unit-area shapes). Where the map is right, the
  pointwise map and its functional map agree; a region whose match the low-frequency map cannot
  explain (a misplaced or sliding region, or a pointwise step that disagreed with ``C``) gets a
  large residual;
- ``commute``: the same relative change of j's distances to the anchors as ``distortion``, with the
  commute-time distance of the first :data:`COMMUTE_K` eigenfunctions, ``|sum_k (phi_k(j) -
  phi_k(a))^2 / lambda_k|^(1/2)``, instead of the geodesic one. It sees only the coarse geometry
  (a smooth drift of the map that keeps the geodesics at the anchors' spacing still changes it)
  and costs no geodesic solve;
- ``fold``: fold-over, the share of the image area of j's one-ring (its faces mapped vertex by vertex
  onto the source) whose orientation disagrees with the source's normals there: 0 where the map
  keeps the orientation, 1 where it mirrors it (an arm mapped onto the other arm, a body turned
  inside out). It enters the model as ``max(0, smoothed fold - FOLD_THRESHOLD)``: a region most of
  whose image is flipped, not the flips a vertex-to-vertex map makes anywhere at its resolution.
  A point cloud's faces are its one-ring triangles, its normals its own (:mod:`corrkit.local_triangles`);
- ``hires``: the map's roughness, the share of the pulled-back first :data:`HIRES_SOURCE_K` source
  eigenfunctions (``Pi Phi_M``) that the first :data:`HIRES_TARGET_K` target eigenfunctions do not
  span, at j: ``|(I - Phi_N Phi_N^+) Pi Phi_M|`` row j over ``|Phi_M(p2p[j])|``. A smooth map pulls
  smooth functions back to smooth ones (0 for an exact isometry); where the matches jitter or
  tear at a scale finer than the low-frequency basis, the pulled-back functions gain high
  frequencies there. No C needed;
- ``stretch``: local metric distortion, ``log max(1, max_e |p2p(e)|_M / |e|_N)`` over the target
  edges e at j (a tear in the map; 0 for an isometry; a point cloud's one-ring edges);
- ``cycle``: forward/backward disagreement, ``|x_j - x_q(p2p[j])|_N`` with ``q`` the backward map
  (source -> target) recovered from ``C`` by nearest neighbour in the same spectral embedding;
- ``entropy`` and ``spread``: of row j of a sparse Sinkhorn coupling on the final embedding, its
  normalised entropy and how far apart on the source its mass lies (an ambiguous match spreads);
- ``descriptor``: the wave-kernel-signature mismatch between j and its match (local shape);
- ``instability``: how far j's match moved over the last steps (``history``), when given.

:func:`corrkit.confidence.map_confidence` smooths them and combines them by its fitted model.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .shape import Shape

#: Offset of the distortion signal's relative deviation, in units of sqrt(area).
DISTORTION_OFFSET = 0.01
#: An anchor of the distortion signal is trusted when its own median distortion against the other
#: anchors is at most TRUST_FACTOR times the anchors' median, or at most TRUST_MIN.
TRUST_FACTOR = 2.0
TRUST_MIN = 0.05
#: Eigenpairs of the commute-time distortion signal (the constant one excluded) and its offset,
#: relative to the median commute-time distance between the target's anchors and its vertices.
#: On the training pairs every k from 15 to 40 and offset from 0.05 to 0.2 scored within 0.01 of
#: each other; these are the middle of that plateau (docs/studies/correction.md).
COMMUTE_K = 30
COMMUTE_OFFSET = 0.1
#: Sizes of the hires signal: the first HIRES_SOURCE_K source eigenfunctions, pulled back, projected on
#: the first HIRES_TARGET_K target ones (50 / 100 scored 0.523 left out by subject, 30 / 100 0.521,
#: 50 / 200 0.522, in the model of ``benchmarks/confidence_flex_fit.py``).
HIRES_SOURCE_K = 50
HIRES_TARGET_K = 100


def stretch_signal(source: Shape, target: Shape, p2p: np.ndarray) -> np.ndarray:
    """``log max(1, max over target edges e at j of |p2p(e)|_M / |e|_N)`` (lengths in sqrt(area) units), ``(n,)``.

    The edges are the mesh's, or a point cloud's one-ring edges (:func:`corrkit.local_triangles.shape_edges`).
    """
    from .local_triangles import shape_edges

    E = shape_edges(target)
    VN, VM = target.vertices, source.vertices
    len_N = np.linalg.norm(VN[E[:, 0]] - VN[E[:, 1]], axis=1) / np.sqrt(target.area)
    len_M = np.linalg.norm(VM[p2p[E[:, 0]]] - VM[p2p[E[:, 1]]], axis=1) / np.sqrt(source.area)
    ratio = len_M / np.maximum(len_N, 1e-12)
    out = np.ones(target.n_vertices)
    np.maximum.at(out, E[:, 0], ratio)
    np.maximum.at(out, E[:, 1], ratio)
    return np.log(out)


def orientation_sign(shape: Shape) -> float:
    """``-1`` when the mesh's faces wind inwards (negative signed volume about its centroid), else ``+1``.

    So two meshes wound in opposite senses still compare as one orientation; a mesh whose signed
    volume is nearly 0 (an open patch) counts as wound as given. A point cloud's triangles
    (:func:`corrkit.local_triangles.shape_triangles`) are wound by its normals, so this tells whether
    they point outwards (each triangle counts up to three times: only the sign matters).
    """
    from .local_triangles import shape_triangles

    V = shape.vertices - shape.vertices.mean(0)
    F = shape_triangles(shape)
    volume = float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum()) / 6.0
    return -1.0 if volume < -1e-3 * shape.area ** 1.5 else 1.0


def fold_signal(source: Shape, target: Shape, p2p: np.ndarray) -> np.ndarray:
    """``(n,)`` in [0, 1]: the share of the image area of j's one-ring whose orientation is flipped on the source.

    Each target face is mapped vertex by vertex (``p2p``) to a triangle of source points; its
    normal is compared with the sum of the source's vertex normals at those points, with both
    meshes' windings made outward (:func:`orientation_sign`). Per vertex: the flipped image area of
    its faces over their whole image area (0 where every image is degenerate). Scale-invariant.
    On a point cloud the faces are its one-ring triangles and the normals its own
    (:mod:`corrkit.local_triangles`: a target cloud's triangles, a source cloud's normals).
    """
    from .local_triangles import shape_normals, shape_triangles

    F = shape_triangles(target)
    img = p2p[F]
    Y = source.vertices[img]
    normal = np.cross(Y[:, 1] - Y[:, 0], Y[:, 2] - Y[:, 0])
    area = np.linalg.norm(normal, axis=1)
    ref = shape_normals(source)[img].sum(1)
    sign = orientation_sign(source) * orientation_sign(target)
    flipped = sign * np.einsum("ij,ij->i", normal, ref) < 0
    n = target.n_vertices
    total = np.bincount(F.ravel(), np.repeat(area, 3), minlength=n)
    bad = np.bincount(F.ravel(), np.repeat(area * flipped, 3), minlength=n)
    return bad / np.maximum(total, 1e-300)


def distortion_signal(source: Shape, target: Shape, p2p: np.ndarray, anchors: np.ndarray,
                      offset: float = DISTORTION_OFFSET, trust: float | None = TRUST_FACTOR,
                      pinned: np.ndarray | None = None) -> np.ndarray:
    """``max_a |d_N(j, a) - d_M(p2p[j], p2p[a])| / (offset + d_N(j, a))`` over the trusted ``anchors``, ``(n,)``.

    Distances in sqrt(area) units, by the heat method; the target's rows are cached per shape, the
    source's are solved for the anchors' images (:func:`corrkit.constraints.landmark_distances`).
    The relative deviation weighs the anchors near j most (a local metric distortion at the
    anchors' spacing) while any anchor whose distance the map does not keep counts (a misplaced
    region, even one that is locally smooth); ``offset`` (about one edge) keeps the heat method's
    error at the anchor itself from counting.

    An anchor that is itself misplaced would make every vertex look distorted, so only trusted
    anchors count: an anchor's own distortion is the median of its row over the other anchors
    (robust while most anchors are right), and it is trusted when that is at most
    ``trust`` times the median over all anchors, or at most :data:`TRUST_MIN`. ``pinned`` target
    vertices (the landmarks) are always trusted; ``trust=None`` trusts every anchor.
    """
    from .constraints import landmark_distances

    anchors = np.asarray(anchors, dtype=np.int64)
    dN = landmark_distances(target, anchors) / np.sqrt(target.area)  # (a, n)
    dM = landmark_distances(source, p2p[anchors]) / np.sqrt(source.area)  # (a, m)
    return _trusted_max(_relative_deviation(dN, dM[:, p2p], offset), anchors, trust, pinned)


def _relative_deviation(dN: np.ndarray, dM: np.ndarray, offset: float) -> np.ndarray:
    """``|dN - dM| / (offset + dN)`` elementwise, where a distance is infinite (another connected component):
    ``1 / offset`` when only one of the two is, 0 when both are (the map keeps the two apart).

    A point cloud's graph can leave single points apart (a FAUST_r vertex cloud: up to 3 of 5000,
    :data:`corrkit.pointcloud.MAX_AGREEMENT_CUT`); computing ``inf / inf`` there gave NaN and a
    RuntimeWarning on every call.
    """
    apart_N, apart_M = ~np.isfinite(dN), ~np.isfinite(dM)
    if not (apart_N.any() or apart_M.any()):
        return np.abs(dN - dM) / (offset + dN)
    both = ~(apart_N | apart_M)
    rel = np.full(dN.shape, 1.0 / offset)
    rel[both] = np.abs(dN[both] - dM[both]) / (offset + dN[both])
    rel[apart_N & apart_M] = 0.0
    return rel


def _trusted_max(rel: np.ndarray, anchors: np.ndarray, trust: float | None, pinned: np.ndarray | None) -> np.ndarray:
    """The maximum over the trusted anchors (rows of ``rel (a, n)``) of the relative deviations, ``(n,)``.

    An anchor's own distortion is the median of its row over the other anchors; it is trusted when
    that is at most ``trust`` times the anchors' median or at most :data:`TRUST_MIN`, and always
    when it is ``pinned`` (see :func:`distortion_signal`); ``trust=None`` trusts every anchor.
    """
    if trust is not None and len(anchors) > 2:
        own = np.median(rel[:, anchors], axis=0)  # each anchor's distortion against the others
        keep = own <= max(float(trust) * float(np.median(own)), TRUST_MIN)
        if pinned is not None and len(pinned):
            keep |= np.isin(anchors, np.asarray(pinned))
        if keep.any():
            rel = rel[keep]
    return rel.max(axis=0)


def commute_embedding(shape: Shape, k: int = COMMUTE_K) -> np.ndarray:
    """``(n, k')``: ``phi_i / sqrt(lambda_i)`` of the unit-area shape's first ``k`` eigenpairs (zero ones dropped).

    Euclidean distances between its rows are the commute-time distances truncated to ``k``
    eigenpairs (scale-invariant: the unit-area shape's); the constant eigenfunction (and one per
    further connected component, whose eigenvalue is also 0) carries no distance and is left out.
    """
    evals, evecs = shape.eigenbasis(min(int(k), shape.n_vertices))
    keep = evals > 1e-9 * max(float(evals.max()), 1e-300)
    return evecs[:, keep] / np.sqrt(evals[keep])


def _row_distances(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Euclidean distances ``(len(X), len(Y))`` between the rows of two embeddings."""
    d = X @ Y.T  # in place from here: at 50k vertices each (a, n) temporary costs tens of ms
    d *= -2.0
    d += (X ** 2).sum(1)[:, None]
    d += (Y ** 2).sum(1)[None]
    np.maximum(d, 0.0, out=d)
    return np.sqrt(d, out=d)


def commute_signal(source: Shape, target: Shape, p2p: np.ndarray, anchors: np.ndarray, k: int = COMMUTE_K,
                   offset: float = COMMUTE_OFFSET, trust: float | None = TRUST_FACTOR,
                   pinned: np.ndarray | None = None) -> np.ndarray:
    """``max_a |c_N(j, a) - c_M(p2p[j], p2p[a])| / (offset * s + c_N(j, a))`` over the trusted ``anchors``, ``(n,)``.

    ``c`` is the commute-time distance of the first ``k`` eigenpairs (:func:`commute_embedding`),
    ``s`` the median of ``c_N`` between the anchors and the target's vertices (so ``offset`` is
    relative and the signal is scale-invariant). The anchors, the trust test and ``pinned`` are
    those of :func:`distortion_signal`. The distances need only the eigenbases: ``(a, n)``
    products in ``k`` dimensions, no geodesic solve.
    """
    anchors = np.asarray(anchors, dtype=np.int64)
    EM = commute_embedding(source, k)
    dN, scale, width = _target_commute_rows(target, anchors, k, EM.shape[1])
    EM = EM[:, :width]
    rel = _row_distances(EM[p2p[anchors]], EM[p2p])  # (a, n): between the images
    rel -= dN  # rel = |d_M - d_N| / (offset * scale + d_N), in place
    np.abs(rel, out=rel)
    rel /= float(offset) * scale + dN
    return _trusted_max(rel, anchors, trust, pinned)


_COMMUTE_ROWS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _target_commute_rows(target, anchors: np.ndarray, k: int, source_width: int) -> tuple[np.ndarray, float, int]:
    """The target's ``(a, n)`` commute-time rows of ``anchors``, their median and the width used, cached per shape.

    They depend only on the target and the anchors, so a session's later calls (another map of
    the same pair) reuse them; the width is that of the narrower embedding of the two shapes (a
    small or disconnected mesh may keep fewer columns).
    """
    EN = commute_embedding(target, k)
    width = min(EN.shape[1], int(source_width))
    key = (int(k), width, anchors.tobytes())
    entry = _COMMUTE_ROWS.setdefault(target, {})
    if key not in entry:
        entry.clear()  # one anchor set per target at a time (the anchors change only with the landmarks)
        EN = EN[:, :width]
        dN = _row_distances(EN[anchors], EN)
        entry[key] = (dN, max(float(np.median(dN)), 1e-12), width)
    return entry[key]


def residual_signal(source: Shape, target: Shape, p2p: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``|Phi_N(j) C - Phi_M(p2p[j])| / |Phi_M(p2p[j])|`` ``(n,)``: how far j's match is from ``C``'s prediction.

    ``C (k_N, k_M)`` maps source coefficients to target ones (``Pi Phi_M ~ Phi_N C``), so row j of
    ``Phi_N C`` is where ``C`` expects j's match in the source's spectral embedding. Both embeddings
    are of the unit-area shapes (scale-invariant); ``|Phi_M(i)| >= 1`` (the constant eigenfunction is
    1 on a unit-area shape), so the ratio is always defined. 0 for an exact map whose ``C`` is exact.
    """
    kN, kM = C.shape
    _, phi_M = source.eigenbasis(kM)
    _, phi_N = target.eigenbasis(kN)
    matched = phi_M[p2p, :kM]
    return np.linalg.norm(phi_N[:, :kN] @ C - matched, axis=1) / np.maximum(np.linalg.norm(matched, axis=1), 1e-12)


def hires_signal(source: Shape, target: Shape, p2p: np.ndarray, k_source: int = HIRES_SOURCE_K,
                 k_target: int = HIRES_TARGET_K) -> np.ndarray:
    """``|(I - Phi_N Phi_N^+) Pi Phi_M|_j / |Phi_M(p2p[j])|`` ``(n,)``: the part beyond the basis.

    ``Pi Phi_M`` holds the first ``k_source`` source eigenfunctions pulled back to the target by
    ``p2p``; ``Phi_N^+ = Phi_N^T A_N`` projects on the first ``k_target`` target eigenfunctions
    (mass-orthonormal). Unit-area eigenbases, so scale-invariant; ``|Phi_M(i)| >= 1`` (the
    constant eigenfunction), so the ratio is defined. 0 for an exact isometry with the same spectrum
    (each pulled-back eigenfunction is a target one), large where the map is rough at a finer scale.
    """
    km = min(int(k_source), source.n_vertices)
    kn = min(int(k_target), target.n_vertices)
    pulled = source.eigenbasis(km)[1][p2p, :km]
    B = target.eigenbasis(kn)[1][:, :kn]
    rest = pulled - B @ (B.T @ (target.mass[:, None] * pulled))
    return np.linalg.norm(rest, axis=1) / np.maximum(np.linalg.norm(pulled, axis=1), 1e-12)


def backward_map(C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray) -> np.ndarray:
    """The source -> target map ``q (m,)`` of ``C``: each row of ``Phi_M C^T`` to its nearest row of ``Phi_N``."""
    from .maps import nearest_neighbors

    kN, kM = C.shape
    return nearest_neighbors(phi_M[:, :kM] @ C.T, phi_N[:, :kN])


def cycle_signal(source: Shape, target: Shape, p2p: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``|x_j - x_q(p2p[j])|`` on the target (sqrt(area) units) with ``q`` = :func:`backward_map`, ``(n,)``."""
    kN, kM = C.shape
    _, phi_M = source.eigenbasis(kM)
    _, phi_N = target.eigenbasis(kN)
    q = backward_map(C, phi_M, phi_N)
    V = target.vertices
    return np.linalg.norm(V - V[q[p2p]], axis=1) / np.sqrt(target.area)


def coupling_signals(source: Shape, target: Shape, C: np.ndarray, knn: int = 20, epsilon: float = 0.1,
                     iterations: int = 20) -> dict[str, np.ndarray]:
    """``{"entropy", "spread"}`` ``(n,)`` of a sparse Sinkhorn coupling of ``C`` (how ambiguous each match is).

    The coupling is the fast Sinkhorn filter's (:mod:`corrkit.sinkhorn`) between ``Phi_N`` and
    ``Phi_M C^T`` with vertex-area marginals (``knn`` candidates per target vertex, ``epsilon``
    relative to the mean cost). ``entropy``: each target row's entropy divided by ``log(knn)``
    (in [0, 1]); ``spread``: the row's coupling-weighted mean distance on the source (sqrt(area)
    units) from its candidates to their weighted centre, i.e. how far apart on the surface the
    plausible matches lie.
    """
    from .sinkhorn import knn_support, sinkhorn

    kN, kM = C.shape
    _, phi_M = source.eigenbasis(kM)
    _, phi_N = target.eigenbasis(kN)
    support = knn_support(phi_N[:, :kN], phi_M[:, :kM] @ C.T, knn)
    res = sinkhorn(support, target.mass, source.mass, epsilon, True, iterations)
    s = res.support
    p = np.exp(res.u[s.rows] + res.log_kernel + res.v[s.cols])
    row_sum = np.bincount(s.rows, p, minlength=s.n)
    q = p / np.maximum(row_sum[s.rows], 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(q > 0, -q * np.log(q), 0.0)
    entropy = np.bincount(s.rows, h, minlength=s.n) / np.log(max(knn, 2))
    X = source.vertices[s.cols]
    centre = np.stack([np.bincount(s.rows, q * X[:, d], minlength=s.n) for d in range(3)], axis=1)
    dist = np.linalg.norm(X - centre[s.rows], axis=1)
    spread = np.bincount(s.rows, q * dist, minlength=s.n) / np.sqrt(source.area)
    return {"entropy": entropy, "spread": spread}


def descriptor_signal(source: Shape, target: Shape, p2p: np.ndarray, k: int = 100, energies: int = 50) -> np.ndarray:
    """``|WKS_N(j) - WKS_M(p2p[j])|`` ``(n,)``: the local-shape mismatch of each match.

    Wave kernel signatures (:func:`corrkit.descriptors.wks`) of both shapes from their first ``k``
    eigenpairs (unit-area shapes), each column normalised to unit L2 norm for the unit-area mass, compared per match.
    """
    from .descriptors import normalize_columns, wks

    k = min(k, source.n_vertices, target.n_vertices)
    dM = normalize_columns(wks(*source.eigenbasis(k), energies), source.mass)
    dN = normalize_columns(wks(*target.eigenbasis(k), energies), target.mass)
    return np.linalg.norm(dN - dM[p2p], axis=1) / np.sqrt(energies)


def instability_signal(source: Shape, p2p: np.ndarray, history: Sequence[np.ndarray]) -> np.ndarray:
    """The largest distance on the source (sqrt(area) units) between ``p2p[j]`` and j's match in ``history``."""
    out = np.zeros(len(p2p))
    V = source.vertices
    for previous in history:
        previous = np.asarray(previous)
        if previous.shape == p2p.shape:
            out = np.maximum(out, np.linalg.norm(V[p2p] - V[previous], axis=1))
    return out / np.sqrt(source.area)
