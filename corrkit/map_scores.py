"""Ground-truth-free scores of a pointwise map between farthest-point samples of two shapes.

Used to rank initial hypotheses (:mod:`corrkit.hypotheses`). Every score is computed from the
shapes and the map alone:

- ``distortion``: mean ``|d_N(a, b) - d_M(q_a, q_b)|`` over all sample pairs, in biharmonic
  distance (Lipman et al. 2010; smooth, isometry-invariant and cheap from the eigenbasis), each
  shape's distances divided by their mean (lower is better; an isometry gives ~0);
- ``orientation``: the fraction of target samples around which the map keeps the orientation of
  the surface (the sign of the determinant of the least-squares 2x2 map between the tangent planes,
  from the sample's nearest samples and their images); 1 for an orientation-preserving map, 0 for
  its mirror, ~0.5 for a scrambled one. It needs consistently oriented meshes, as the
  orientation-preserving term of the initial fit does;
- ``coverage``: the fraction of source samples hit;
- ``cycle``: mean biharmonic distance (relative) between each source sample and its round trip
  through the reverse map recovered from the same ``C``;
- ``laplacian``: the Laplacian-commutativity residual ``||C L_M - L_N C|| / ||C||`` (eigenvalues
  divided by the largest), ``embedding``: ZoomOut's residual ``||Phi_N - Pi Phi_M C^T||^2``;
- ``wks_band`` (:class:`DescriptorBand`): how well the map keeps the wave kernel signature of the
  samples in a middle band of energies, relative to random sample pairs. It sees what the
  low-frequency scores miss on human bodies: a left-right swap combined with a front-back turn of
  the torso (an orientation-preserving map that keeps the low eigenfunctions, docs/studies/auto_search.md);
- ``twist`` (:func:`twist_score`, on denser samples, for the best few candidates): the 95th
  percentile of the angle between the local rotations of the map at neighbouring samples. A
  180-degree turn of a body keeps the orientation and the low eigenfunctions but must twist where
  its turned parts meet the parts the descriptors hold in place (ankles, neck);
- ``landmarks`` (only when the user gave landmarks, :class:`LandmarkGeometry`): how much the map
  changes each sample's geodesic distance to each landmark (in sqrt(area) units), averaged
  (:func:`landmark_residuals`). The landmarks are user input, not ground truth: a candidate that
  contradicts them (e.g. a mirror image) scores high.

Conventions: ``q[a]`` is the source sample matched to target sample ``a``; ``C`` is
``(k_N, k_M)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .maps import nearest_neighbors


def biharmonic_embedding(evals: np.ndarray, evecs: np.ndarray) -> np.ndarray:
    """Rows whose Euclidean distances are biharmonic distances: ``phi_i / lambda_i``, ``i >= 2``.

    ``evals (k,)`` ascending with ``evals[0] ~ 0`` (one connected component); ``evecs (n, k)``.
    """
    return evecs[:, 1:] / np.maximum(evals[1:], 1e-12)[None, :]


def pairwise_distances(X: np.ndarray) -> np.ndarray:
    """Euclidean distances between all rows of ``X``, ``(n, n)``."""
    sq = np.einsum("ij,ij->i", X, X)
    D2 = sq[:, None] + sq[None, :] - 2.0 * (X @ X.T)
    np.maximum(D2, 0.0, out=D2)
    return np.sqrt(D2)


@dataclass
class SampleGeometry:
    """Per-pair data the scores need, computed once: distances, neighbours and tangent frames.

    ``D_M (s_M, s_M)``, ``D_N (s_N, s_N)``: relative biharmonic distances among samples;
    ``nbrs_N (s_N, r)``: each target sample's ``r`` nearest target samples (Euclidean);
    ``off_N (s_N, r, 2)``: their offsets in the target sample's tangent frame; ``pos_M (s_M, 3)``
    and ``frame_M (s_M, 2, 3)``: source sample positions and tangent frames.
    """

    D_M: np.ndarray | None
    D_N: np.ndarray | None
    nbrs_N: np.ndarray
    off_N: np.ndarray
    pos_M: np.ndarray
    frame_M: np.ndarray
    desc_M: np.ndarray | None = None
    desc_N: np.ndarray | None = None

    @classmethod
    def build(cls, pair, neighbours: int = 6, desc_M: np.ndarray | None = None,
              desc_N: np.ndarray | None = None, distances: bool = True) -> SampleGeometry:
        """From a :class:`corrkit.sampled_pair.SampledPair`; ``desc_*`` are per-vertex descriptors ``(n, p)``
        (columns of unit L2 norm), for the descriptor-preservation score. ``distances=False`` skips
        the biharmonic distances (``distortion`` and ``cycle`` then cannot be computed)."""
        from scipy.spatial import cKDTree

        from .geometry import tangent_frames

        D_M = D_N = None
        if distances:
            D_M = pairwise_distances(biharmonic_embedding(pair.evals_M, pair.phi_M))
            D_N = pairwise_distances(biharmonic_embedding(pair.evals_N, pair.phi_N))
            D_M /= max(D_M.mean(), 1e-300)
            D_N /= max(D_N.mean(), 1e-300)
        src, tgt = pair.source, pair.target
        pos_N = tgt.vertices[pair.idx_N]
        nbrs = cKDTree(pos_N).query(pos_N, neighbours + 1)[1][:, 1:]
        t1, t2 = tangent_frames(sample_normals(tgt, pair.idx_N))
        off = pos_N[nbrs] - pos_N[:, None, :]
        off_N = np.stack([np.einsum("ird,id->ir", off, t1), np.einsum("ird,id->ir", off, t2)], axis=2)
        s1, s2 = tangent_frames(sample_normals(src, pair.idx_M))
        dM = dN = None
        if desc_M is not None and desc_N is not None:
            # Rows scaled by sqrt(area) so the score does not depend on the meshes' size.
            dM = desc_M[pair.idx_M] * np.sqrt(src.area / desc_M.shape[1])
            dN = desc_N[pair.idx_N] * np.sqrt(tgt.area / desc_N.shape[1])
        return cls(D_M, D_N, nbrs, off_N, src.vertices[pair.idx_M], np.stack([s1, s2], axis=1), dM, dN)


def sample_normals(shape, idx: np.ndarray) -> np.ndarray:
    """Unit normals ``(len(idx), 3)`` at vertices ``idx``: area-weighted face normals of a mesh, and
    of a point cloud its :attr:`~corrkit.shape.Shape.normals` (the file's, or PCA normals turned
    outward), the normals the initial fit's orientation term uses (:mod:`corrkit.fmap`).

    A cloud has no faces: its face normals are all zero, every tangent frame collapses and
    :func:`orientation` scores 0 for every map, so the search cannot tell a map from its mirror.
    """
    from .geometry import vertex_normals

    if len(shape.faces) == 0:
        return np.asarray(shape.normals)[idx]
    return vertex_normals(shape.vertices, shape.faces)[idx]


def distortion(geom: SampleGeometry, q: np.ndarray) -> float:
    """Mean relative biharmonic-distance distortion of the sampled map ``q`` (0 for an isometry)."""
    return float(np.abs(geom.D_N - geom.D_M[np.ix_(q, q)]).mean())


def orientation(geom: SampleGeometry, q: np.ndarray) -> float:
    """Fraction of target samples around which ``q`` preserves orientation (see the module docstring)."""
    img = geom.pos_M[q[geom.nbrs_N]] - geom.pos_M[q][:, None, :]  # (s_N, r, 3)
    frame = geom.frame_M[q]  # (s_N, 2, 3)
    img2 = np.einsum("ird,ied->ire", img, frame)  # (s_N, r, 2)
    # sign(det A) of the least-squares A with img2 ~ off_N A^T equals sign(det(img2^T off_N))
    G = np.einsum("ire,irf->ief", img2, geom.off_N)
    det = G[:, 0, 0] * G[:, 1, 1] - G[:, 0, 1] * G[:, 1, 0]
    return float((det > 0).mean())


def descriptor_residual(geom: SampleGeometry, q: np.ndarray) -> float:
    """Mean squared difference of the descriptors at matched samples, relative to random pairs."""
    diff = geom.desc_N - geom.desc_M[q]
    ref = float(np.mean((geom.desc_N.mean(axis=0) - geom.desc_M.mean(axis=0)) ** 2) + geom.desc_N.var(axis=0).sum()
                / geom.desc_N.shape[1] + geom.desc_M.var(axis=0).sum() / geom.desc_M.shape[1])
    return float(np.mean(diff**2) / max(ref, 1e-300))


def coverage(q: np.ndarray, n_source: int) -> float:
    """Fraction of the ``n_source`` source samples that ``q`` hits."""
    return float(len(np.unique(q)) / max(n_source, 1))


def cycle_error(pair, geom: SampleGeometry, C: np.ndarray, q: np.ndarray) -> float:
    """Mean relative biharmonic distance between each source sample and its round trip.

    The reverse map sends source sample ``b`` to the target sample ``a`` whose ``(Phi_N C)[a]`` is
    nearest to ``Phi_M[b]`` (the adjoint form for ``C^T``); the round trip is ``q[r[b]]``.
    """
    kN, kM = C.shape
    r = nearest_neighbors(pair.phi_M[:, :kM], pair.phi_N[:, :kN] @ C, threads=1)
    back = q[r]
    return float(geom.D_M[back, np.arange(len(back))].mean())


def laplacian_residual(C: np.ndarray, evals_M: np.ndarray, evals_N: np.ndarray) -> float:
    """``||C diag(l_M) - diag(l_N) C||_F / ||C||_F`` with eigenvalues divided by the largest in use."""
    kN, kM = C.shape
    scale = max(float(evals_N[:kN].max()), 1e-12)
    R = C * (evals_M[None, :kM] - evals_N[:kN, None]) / scale
    return float(np.linalg.norm(R) / max(np.linalg.norm(C), 1e-300))


def embedding_residual(pair, C: np.ndarray, q: np.ndarray) -> float:
    """ZoomOut's residual: mean ``||Phi_N[a] - (Phi_M C^T)[q_a]||^2`` over target samples."""
    kN, kM = C.shape
    diff = pair.phi_N[:, :kN] - pair.phi_M[q, :kM] @ C.T
    return float(np.einsum("ij,ij->", diff, diff) / len(diff))


def edge_graph(shape, neighbours: int = 8):
    """Sparse symmetric graph of a shape's edges weighted by their length (user units), ``(n, n)`` CSR.

    A mesh's unique edges; a point cloud's ``neighbours`` nearest neighbours.
    """
    import scipy.sparse as sp

    from .geometry import edges

    V = np.asarray(shape.vertices, float)
    if shape.is_point_cloud:
        from scipy.spatial import cKDTree

        nbrs = cKDTree(V).query(V, neighbours + 1)[1][:, 1:]
        E = np.stack([np.repeat(np.arange(len(V)), neighbours), nbrs.ravel()], axis=1)
    else:
        E = edges(np.asarray(shape.faces, dtype=np.int64))
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    G = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(len(V), len(V))).tocsr()
    return G.maximum(G.T)


@dataclass
class LandmarkGeometry:
    """What :func:`landmark_residuals` needs for one pair and its landmarks, computed once.

    ``D_M (s_M, l)`` and ``D_N (s_N, l)``: graph-geodesic distances (Dijkstra along the edges) from
    every source (target) sample to each source (target) landmark, divided by the square root of
    that shape's area, so both are in the units of the FAUST error and do not depend on the meshes'
    units. Geodesic rather than biharmonic: biharmonic distances are dominated by the lowest
    eigenfunctions, which are left/right symmetric on a body, so they barely tell a side from the
    other.
    """

    D_M: np.ndarray
    D_N: np.ndarray

    @classmethod
    def build(cls, pair, landmarks: np.ndarray) -> LandmarkGeometry:
        """From a :class:`corrkit.sampled_pair.SampledPair` and ``(l, 2)`` landmarks ``[source, target]``."""
        from scipy.sparse.csgraph import dijkstra

        landmarks = np.asarray(landmarks, dtype=np.int64).reshape(-1, 2)
        out = []
        for shape, idx, lm in ((pair.source, pair.idx_M, landmarks[:, 0]), (pair.target, pair.idx_N, landmarks[:, 1])):
            D = dijkstra(edge_graph(shape), directed=False, indices=np.unique(lm))
            rows = np.searchsorted(np.unique(lm), lm)
            D = D[rows][:, idx].T  # (samples, l)
            # another component than the landmark's: as far as anything on the shape (never inf)
            finite = np.isfinite(D)
            D = np.where(finite, D, D[finite].max(initial=0.0))
            out.append(D / np.sqrt(max(float(shape.area), 1e-300)))
        return cls(*out)


@dataclass
class DescriptorBand:
    """Sampled wave kernel signatures of a pair in one band of energies (for :func:`band_residual`).

    ``d_M (s_M, b)``, ``d_N (s_N, b)``: the WKS (:func:`corrkit.descriptors.wks`) of the samples on
    ``k`` eigenpairs, at ``n_energies`` log-energies spread over the *source's* spectrum (both shapes
    are unit-area, so one set of energies means the same scale on both) and kept in columns
    ``band = (start, stop)``; each column divided by its root mean square over both shapes.
    ``ref``: the mean squared difference of all (target, source) sample pairs, the residual of a
    map that ignores the descriptors.
    """

    d_M: np.ndarray
    d_N: np.ndarray
    ref: float

    @classmethod
    def build(cls, pair, k: int = 100, n_energies: int = 60, band: tuple[int, int] = (20, 40)) -> DescriptorBand:
        """From a :class:`corrkit.sampled_pair.SampledPair` (its shapes' first ``k`` eigenpairs)."""
        from .descriptors import wks

        eM, pM = pair.source.eigenbasis(k)
        eN, pN = pair.target.eigenbasis(k)
        lam = eM[eM > 1e-9 * max(float(eM.max()), 1e-300)]
        bounds = (float(np.log(lam.min())), float(np.log(lam.max())))
        a, b = band
        dM = wks(eM, pM[pair.idx_M], n_energies, bounds=bounds)[:, a:b]
        dN = wks(eN, pN[pair.idx_N], n_energies, bounds=bounds)[:, a:b]
        scale = np.sqrt((dN**2).mean(axis=0) + (dM**2).mean(axis=0)) + 1e-300
        dM, dN = dM / scale, dN / scale
        # mean over all pairs of ||dN[a] - dM[b]||^2, without forming the (s_N, s_M) matrix
        ref = float((dN**2).sum(1).mean() + (dM**2).sum(1).mean() - 2.0 * dN.mean(0) @ dM.mean(0))
        return cls(dM, dN, max(ref, 1e-300))


def band_residual(band: DescriptorBand, q: np.ndarray) -> float:
    """Mean squared WKS difference of the matched samples ``(a, q[a])`` over that of random pairs."""
    diff = band.d_N - band.d_M[q]
    return float(np.einsum("ij,ij->", diff, diff) / len(diff) / band.ref)


def filtered_local_maps(pair, q: np.ndarray, pool: int = 16, keep: int = 6, cos: float = 0.5) -> dict:
    """Least-squares 2x2 maps between the tangent planes of the sampled map ``q``, on filtered neighbourhoods.

    For every target sample ``a``: its neighbours among the ``pool`` nearest target samples whose
    normals, and whose images' normals, are within ``arccos(cos)`` of those of ``a`` and of ``q[a]``
    (the first ``keep`` of them: nearest samples across a thin limb are left out, which makes the
    unfiltered estimate of :func:`orientation` noise on arms and feet). ``pair`` is a
    :class:`corrkit.sampled_pair.SampledPair` (positions and normals of its samples are used).
    Returns ``nb (s, pool)`` the nearest target samples, ``ok (s, pool)`` those kept, ``A (s, 2, 2)``
    the local maps (target tangent coordinates -> source tangent coordinates), ``counted (s,)``
    (at least 3 neighbours kept) and the frames ``FN``, ``FM`` ``(s, 3, 3)`` (columns: two tangents
    and the normal, at the target sample and at its image).
    """
    from scipy.spatial import cKDTree

    from .geometry import tangent_frames

    src, tgt = pair.source, pair.target
    pN, nN = tgt.vertices[pair.idx_N], tgt.normals[pair.idx_N]
    pM, nM = src.vertices[pair.idx_M], src.normals[pair.idx_M]
    nb = cKDTree(pN).query(pN, min(pool, len(pN) - 1) + 1)[1][:, 1:]
    ok = (np.einsum("ijd,id->ij", nN[nb], nN) > cos) & (np.einsum("ijd,id->ij", nM[q[nb]], nM[q]) > cos)
    ok &= np.cumsum(ok, axis=1) <= keep
    t1, t2 = tangent_frames(nN)
    s1, s2 = tangent_frames(nM[q])
    off, img = pN[nb] - pN[:, None], pM[q[nb]] - pM[q][:, None]
    o = np.stack([np.einsum("ird,id->ir", off, t1), np.einsum("ird,id->ir", off, t2)], 2) * ok[..., None]
    m = np.stack([np.einsum("ird,id->ir", img, s1), np.einsum("ird,id->ir", img, s2)], 2) * ok[..., None]
    A = np.einsum("ire,irf->ief", m, o) @ np.linalg.pinv(np.einsum("ire,irf->ief", o, o))
    return {"nb": nb, "ok": ok, "A": A, "counted": ok.sum(1) >= 3,
            "FN": np.stack([t1, t2, nN], axis=2), "FM": np.stack([s1, s2, nM[q]], axis=2)}


def rotation_angles(pair, q: np.ndarray) -> np.ndarray:
    """Angles (degrees) between the local rotations of the sampled map ``q`` at neighbouring samples.

    From :func:`filtered_local_maps`: the rotation part ``U`` of each local map (polar
    decomposition) and the 3D rotation ``R_a = F_M diag(U, 1) F_N^T`` from the target's frame at
    ``a`` to the source's at ``q[a]``; over the kept neighbour pairs ``(a, b)`` of samples with at
    least 3 kept neighbours and a local map that keeps the orientation, the angle of ``R_a^T R_b``.
    """
    loc = filtered_local_maps(pair, q)
    A, ok, nb = loc["A"], loc["ok"], loc["nb"]
    W, _, Vt = np.linalg.svd(A)
    good = loc["counted"] & (np.linalg.det(A) > 0)
    R2 = np.zeros((len(q), 3, 3))
    R2[:, :2, :2] = W @ Vt
    R2[:, 2, 2] = 1.0
    R = loc["FM"] @ R2 @ np.transpose(loc["FN"], (0, 2, 1))
    a, j = np.nonzero(ok)
    b = nb[a, j]
    use = good[a] & good[b]
    rel = np.einsum("pji,pjk->pik", R[a[use]], R[b[use]])  # R_a^T R_b
    return np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)))


def twist_score(pair, q: np.ndarray, percentile: float = 95.0) -> float:
    """How much the sampled map ``q`` twists: the ``percentile`` of :func:`rotation_angles` (degrees).

    A smooth map between two poses changes its local rotation slowly (the bending at the joints);
    a map that turns one part of a body against another (a left-right swap of a human that keeps
    the orientation) twists where they meet. 180 when no neighbourhood keeps the orientation (a
    mirror image).
    """
    ang = rotation_angles(pair, q)
    return float(np.percentile(ang, percentile)) if len(ang) else 180.0


def landmark_residuals(lm: LandmarkGeometry, q: np.ndarray) -> np.ndarray:
    """Per landmark ``(l,)``: how much the sampled map ``q`` changes the distances to the landmark.

    For the landmark pair ``(s, t)``, over target samples ``a``: the mean of
    ``|d_N(a, t) / mean_a d_N(a, t) - d_M(q_a, s) / mean_a d_M(q_a, s)|`` (:class:`LandmarkGeometry`).
    Each shape's distances to its landmark are divided by their mean over the samples, so a shape
    whose distances are all longer (another body, or a mesh with a shortcut where two parts touch)
    does not count against every candidate. A near-isometric map keeps every point's distance to
    each landmark; a mirror image or a scrambled map that still fits the landmarks themselves (the
    fit's landmark descriptors pull their neighbourhoods right) does not, unless the landmark lies
    on the plane of symmetry. The absolute and rank-correlation variants lost on training
    (``benchmarks/search_landmarks_study.py``, docs/studies/auto_search.md).
    """
    dN, dM = lm.D_N, lm.D_M[q]
    return np.abs(dN / np.maximum(dN.mean(axis=0), 1e-300) - dM / np.maximum(dM.mean(axis=0), 1e-300)).mean(axis=0)


def ranking_scores(pair, geom: SampleGeometry, C: np.ndarray, q: np.ndarray,
                   landmarks: LandmarkGeometry | None = None, band: DescriptorBand | None = None) -> dict[str, float]:
    """The scores the hypothesis search ranks by (embedding, Laplacian, orientation, with ``band``
    the WKS band residual :func:`band_residual`, and with ``landmarks`` their mean residual
    :func:`landmark_residuals`) and coverage."""
    out = {
        "embedding": embedding_residual(pair, C, q),
        "laplacian": laplacian_residual(C, pair.evals_M, pair.evals_N),
        "orientation": orientation(geom, q),
        "coverage": coverage(q, len(pair.idx_M)),
    }
    if band is not None:
        out["wks_band"] = band_residual(band, q)
    if landmarks is not None:
        out["landmarks"] = float(landmark_residuals(landmarks, q).mean())
    return out


def all_scores(pair, geom: SampleGeometry, C: np.ndarray, q: np.ndarray) -> dict[str, float]:
    """Every score of the module docstring for the sampled map ``q`` recovered from ``C``."""
    return {
        "distortion": distortion(geom, q),
        "orientation": orientation(geom, q),
        "coverage": coverage(q, len(pair.idx_M)),
        "cycle": cycle_error(pair, geom, C, q),
        "laplacian": laplacian_residual(C, pair.evals_M, pair.evals_N),
        "embedding": embedding_residual(pair, C, q),
        **({"descriptor": descriptor_residual(geom, q)} if geom.desc_M is not None else {}),
    }


def probe_confidence(source, target, p2p: np.ndarray) -> float:
    """Mean over the target of the correction loop's confidence of the dense map ``p2p``, without its geodesic term.

    :data:`corrkit.confidence.MODEL` with its coefficients for the residual, commute-time and
    fold-over signals and its intercept, the distortion term left out: that term needs geodesic
    distances from 128 anchors (1.7 s at 5k vertices the first time, against about 0.05 s for the
    others), and on FAUST_r training pairs the model without it told right refined maps from wrong
    ones as well as the full model (AUROC 0.975 against 0.955; docs/studies/auto10.md). Used by
    :func:`corrkit.hypotheses.confidence_rerank` and by ``cloud_normals`` ``choose``.

    A partial source's map (``-1`` on the target vertices with no counterpart) is scored on its matched
    vertices, each unmatched one standing in for its nearest matched vertex as in
    :func:`corrkit.confidence.map_confidence` (a map with every vertex ``-1`` scores 0). It raised a
    ``ValueError``, so ``choose`` failed on a partial mesh against a clean cloud (round 17).
    """
    from . import confidence as cf
    from .cancel import checkpoint

    checkpoint()  # after the probe's last step, before its score (cancel)
    model = probe_model()
    names = [k for k, v in model.coefficients.items() if v]
    p2p = np.asarray(p2p, dtype=np.int64)
    matched = p2p >= 0
    if not matched.any():
        return 0.0
    if not matched.all():
        p2p = p2p[cf.unmatched_stand_ins(target, p2p)]
    raw = cf.confidence_features(source, target, p2p, None, which=names)
    conf = model(cf.model_inputs(target, raw))
    return float(conf.mean() if matched.all() else conf[matched].mean())


def probe_model():
    """:data:`corrkit.confidence.MODEL` without its geodesic distortion term (:func:`probe_confidence`)."""
    from . import confidence as cf

    return cf.ConfidenceModel(cf.MODEL.intercept, {k: v for k, v in cf.MODEL.coefficients.items() if k != "distortion"})
