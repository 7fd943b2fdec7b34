"""Spectral start hypotheses for a partial target (a study, not in the product): other eigenfunction signs.

A body's low Laplace-Beltrami eigenfunctions are, to a good approximation, even or odd under its
near-symmetries (left-right, and the coarse swaps of limbs that a few eigenfunctions cannot tell
apart). So a map composed with such a symmetry of the *full* shape keeps the low functional map of
the part up to the signs of the full shape's eigenfunctions: with ``A = Phi_P^+ Pi Phi_F`` (``k_P``
functions on the part, ``k_F = ceil(k_P / r)`` on the full shape; ``Pi`` pulls full functions back
by the map), the composed map has ``A diag(s)`` with ``s_i = +-1`` on eigenfunctions 2 to ``K``.
The complete-shape search (:mod:`corrkit.hypotheses`, issue 16) puts such sign priors on a
descriptor fit; for a part the descriptors leave the slanted ``C`` underdetermined (the PFM start
was no better than a random map on FAUST_r training cuts), so the signs are applied to the functional
map of a landmark start instead (the grown anchors, :func:`corrkit.partial_init.grown_anchors`), whose
low part is what the landmarks fix well and whose whole-body flips are what it gets wrong.

Each sign vector's map is refined by a few ZoomOut steps on farthest-point samples in the slanted
sizes, with the landmarks pinned (their rows weighted in every least-squares fit and their matches
fixed), then read out densely. The results are deduplicated and ranked by the geodesic distortion
of :mod:`corrkit.partial_select` with few samples; the best few go on to the product's cheap partial
IFM and its score, next to the grown anchors and their mirror image.

Conventions: ``land[p]`` is the full-shape vertex of part vertex ``p``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

#: Eigenfunctions of the full shape whose signs are varied: 2 to 1 + SIGN_FREE (``2^SIGN_FREE`` maps).
SIGN_FREE = 5
#: Part functions of the first coarse fit (the full shape gets ``ceil(k / r)``) ...
K_START = 6
#: ... refined by coarse ZoomOut up to this many, in steps of K_STEP.
K_END = 30
K_STEP = 3
#: Farthest-point samples of the part (the full shape gets ``samples / r``).
SAMPLES = 600
#: Weight of each landmark's row in the coarse least-squares fits (a row per sample otherwise).
LANDMARK_WEIGHT = 20.0
#: Part samples of the distortion that ranks the sign hypotheses before the cheap refinement.
RANK_SAMPLES = 16


def sign_vectors(free: int = SIGN_FREE) -> list[np.ndarray]:
    """Every ``diag`` of ``1 + free`` signs with the constant eigenfunction's fixed: ``2^free`` vectors,
    all ``+1`` first (the start itself)."""
    out = []
    for signs in itertools.product((1.0, -1.0), repeat=int(free)):
        out.append(np.array((1.0, *signs)))
    return out


def _bases(part, full, ratio: float, k_part: int):
    """``(phi_P, phi_F, mass_P)`` in the common scale (the full shape's unit area, the part's area ``ratio``)."""
    from corrkit.partial import Partiality, common_scale

    partiality = Partiality("target", float(ratio))
    F, P = common_scale(full, part, partiality)  # source = full, target = part
    k_F = partiality.full_size(int(k_part), full.n_vertices)
    return P.eigenbasis(int(k_part))[1], F.eigenbasis(k_F)[1], np.asarray(P.mass)


def coarse_partial_zoomout(phi_P: np.ndarray, phi_F: np.ndarray, s_P: np.ndarray, s_F: np.ndarray,
                           A: np.ndarray, ratio: float, k_end: int, k_step: int,
                           pins: tuple[np.ndarray, np.ndarray] | None = None,
                           weight: float = LANDMARK_WEIGHT) -> tuple[np.ndarray, np.ndarray]:
    """ZoomOut on samples in the slanted sizes from ``A (k_P, k_F)``: ``(A_end, q)``.

    ``s_P``/``s_F`` are the sampled vertices; ``q[a]`` the full sample (an index into ``s_F``) of
    part sample ``a``, by nearest neighbours of ``phi_P[s_P, :k] A`` among ``phi_F[s_F, :k_F]``.
    ``pins = (a, b)``: part samples ``a`` are matched to full samples ``b`` whatever the embedding
    says, and weigh ``weight`` in every fit (the landmarks).
    """
    from corrkit.maps import nearest_neighbors

    P, F = phi_P[s_P], phi_F[s_F]
    w = np.ones(len(s_P))
    if pins is not None:
        w[pins[0]] = float(weight)
    sw = np.sqrt(w)[:, None]

    def match(A):
        q = nearest_neighbors(P[:, :A.shape[0]] @ A, F[:, :A.shape[1]], threads=1)
        if pins is not None:
            q[pins[0]] = pins[1]
        return q

    q = match(A)
    k0 = A.shape[0]
    sizes = list(range(k0 + k_step, k_end, k_step)) + ([k_end] if k_end > k0 else [])
    for k in sizes:
        kf = min(int(math.ceil(k / ratio - 1e-9)), phi_F.shape[1])
        A = np.linalg.lstsq(sw * P[:, :k], sw * F[q, :kf], rcond=None)[0]
        q = match(A)
    return A, q


def sign_hypotheses(part, full, land: np.ndarray, lm_part: np.ndarray, lm_full: np.ndarray, ratio: float,
                    free: int = SIGN_FREE, k_start: int = K_START, k_end: int = K_END, k_step: int = K_STEP,
                    samples: int = SAMPLES, seed: int = 0) -> list[tuple[str, np.ndarray]]:
    """``[(name, land_s (n_P,))]``: the start ``land`` composed with every sign pattern of the full
    shape's eigenfunctions 2 to ``1 + free`` (module docstring), distinct dense maps only.

    ``name`` is ``signs`` and one ``+``/``-`` per varied eigenfunction (``signs+++++`` is the start
    refined the same way); ``ratio`` the area ratio of the slanted sizes.
    """
    from corrkit.geometry import farthest_point_sampling
    from corrkit.maps import nearest_neighbors
    from corrkit.partial import PartIndicator

    ratio = float(min(max(ratio, 0.25), 1.0))
    k_end = min(int(k_end), part.n_vertices - 1)
    phi_P, phi_F, mass_P = _bases(part, full, ratio, k_end)
    land = np.asarray(land, dtype=np.int64)
    lm_part, lm_full = np.asarray(lm_part, dtype=np.int64), np.asarray(lm_full, dtype=np.int64)
    n_F = min(int(math.ceil(samples / ratio)), full.n_vertices)
    s_P = np.unique(np.concatenate([farthest_point_sampling(part.vertices, min(samples, part.n_vertices), seed),
                                    lm_part]))
    s_F = np.unique(np.concatenate([farthest_point_sampling(full.vertices, n_F, seed + 1), lm_full]))
    kf0 = min(int(math.ceil(k_start / ratio - 1e-9)), phi_F.shape[1])
    free = min(int(free), kf0 - 1)
    A0 = phi_P[:, :k_start].T @ (mass_P[:, None] * phi_F[land, :kf0])  # the start's low functional map
    indicator = PartIndicator(full, ratio)
    out, seen = [], set()
    for s in sign_vectors(free):
        d = np.ones(kf0)
        d[:len(s)] = s
        A = A0 * d[None, :]
        # only the full shape's region that this hypothesis covers can be matched (else ZoomOut drifts
        # onto the cut-away region): the part indicator of where its first dense map lands
        first = nearest_neighbors(phi_P[:, :k_start] @ A, phi_F[:, :kf0])
        eta = indicator.update(np.bincount(first, weights=mass_P, minlength=full.n_vertices))
        eta[lm_full] = True
        s_Fh = s_F[eta[s_F]]
        pins = (np.searchsorted(s_P, lm_part), np.searchsorted(s_Fh, lm_full))
        A, q = coarse_partial_zoomout(phi_P, phi_F, s_P, s_Fh, A, ratio, k_end, k_step, pins)
        key = q.tobytes() + s_Fh.tobytes()
        if key in seen:
            continue
        seen.add(key)
        inside = np.flatnonzero(eta)
        dense = inside[nearest_neighbors(phi_P[:, :A.shape[0]] @ A, phi_F[inside, :A.shape[1]])]
        dense[lm_part] = lm_full
        out.append(("signs" + "".join("+" if v > 0 else "-" for v in s[1:]), dense))
    return out


def ranked_sign_hypotheses(part, full, land: np.ndarray, lm_part: np.ndarray, lm_full: np.ndarray,
                           ratio: float, keep: int, samples: int = RANK_SAMPLES,
                           **options) -> list[tuple[str, np.ndarray, float]]:
    """The ``keep`` sign hypotheses (:func:`sign_hypotheses`) of least score, best first, as
    ``(name, land_s, score)``: :func:`corrkit.partial_select.map_score` with a ``samples``-point
    distortion (a cheap pre-selection before the cheap IFM)."""
    from corrkit.partial_select import MapDistortion, map_score

    found = sign_hypotheses(part, full, land, lm_part, lm_full, ratio, **options)
    scorer = MapDistortion(part, full, samples=samples, lm_part=lm_part, lm_full=lm_full)
    scored = [(name, m, map_score(scorer, m)[0]) for name, m in found]
    scored.sort(key=lambda t: t[2])
    return scored[:max(0, int(keep))]


#: Self-maps of the full shape (:func:`full_symmetries`): basis size of the coarse ZoomOut on samples ...
SYM_K_END = 40
#: ... and the largest relative geodesic distortion of a self-map that counts as a near-symmetry.
SYM_MAX_DISTORTION = 0.08


def full_symmetries(full, free: int = SIGN_FREE, k_end: int = SYM_K_END, samples: int = 500, seed: int = 0,
                    max_distortion: float = SYM_MAX_DISTORTION) -> list[tuple[str, np.ndarray, float]]:
    """The complete full shape's near-symmetries: ``[(name, sigma (n_F,), distortion)]``, identity left out.

    The complete-shape recipe of :mod:`corrkit.hypotheses` on the pair (full, full): ``diag(1, s)``
    for every sign vector ``s`` of eigenfunctions 2 to ``1 + free``, each refined by coarse ZoomOut
    on samples (:func:`corrkit.hypotheses.coarse_zoomout`), read out densely; kept when its geodesic
    distortion (:class:`corrkit.partial_select.MapDistortion`, the full shape against itself) is
    below ``max_distortion``, it moves the shape (mean displacement over a tenth of its root area) and
    differs from the self-maps kept before (mean displacement between them over 0.05).
    Unlike a part's, a complete body's low eigenfunctions are clean enough for this (issue 16).
    """
    from corrkit.partial_select import MapDistortion
    from corrkit.sampled_pair import SampledPair, coarse_zoomout

    pair = SampledPair.build(full, full, int(k_end), min(int(samples), full.n_vertices), seed)
    seen, out = set(), []
    scorer = MapDistortion(full, full, samples=RANK_SAMPLES)
    size = math.sqrt(float(full.area))
    for s in sign_vectors(free)[1:]:
        C, q = coarse_zoomout(pair, np.diag(s), int(k_end), 2)
        if q.tobytes() in seen:
            continue
        seen.add(q.tobytes())
        sigma = pair.dense(C)  # full vertex -> its image (target = source = full)
        moved = float(np.linalg.norm(full.vertices[sigma] - full.vertices, axis=1).mean()) / size
        if moved < 0.1:
            continue
        # sign vectors differing only in eigenfunctions ZoomOut re-fits land on the same symmetry
        if any(float(np.linalg.norm(full.vertices[sigma] - full.vertices[o], axis=1).mean()) < 0.05 * size
               for _, o, _ in out):
            continue
        dist = scorer(sigma)
        if dist <= max_distortion:
            out.append(("sym" + "".join("+" if v > 0 else "-" for v in s[1:]), sigma, dist))
    out.sort(key=lambda t: t[2])
    return out
