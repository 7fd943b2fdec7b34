"""Several initial hypotheses for a pair, refined cheaply on samples, and ranked without ground truth.

A descriptor-only initial map has three weak spots: intrinsic symmetry (left/right), the sign and
order ambiguity of the low Laplace-Beltrami eigenfunctions, and a single fit that can land in the
wrong basin. This module generates several candidate functional maps, refines each by a few ZoomOut
steps on farthest-point samples (:class:`SampledPair`, :func:`coarse_zoomout`) and scores the
refined maps by intrinsic criteria (:mod:`corrkit.map_scores`).

Conventions (corrkit.maps): M = source, N = target; a pointwise map over the target ``q[a]`` gives
the source sample matched to target sample ``a``; ``C`` is ``(k_N, k_M)`` and carries source
coefficients to target coefficients.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .cancel import checkpoint
from .descriptor_fit import DescriptorFit
from .maps import nearest_neighbors


@dataclass
class SampledPair:
    """Eigenbases of a pair restricted to farthest-point samples, with nested QR factors.

    ``phi_M (s_M, k)``, ``phi_N (s_N, k)`` are the sampled rows of the first ``k`` eigenfunctions;
    ``idx_M``/``idx_N`` the sampled vertices. The first ``k'`` columns of ``phi_N`` are
    ``Q[:, :k'] R[:k', :k']``, so a least-squares functional map of any size costs one triangular solve.
    """

    source: object
    target: object
    evals_M: np.ndarray
    evals_N: np.ndarray
    phi_M: np.ndarray
    phi_N: np.ndarray
    idx_M: np.ndarray
    idx_N: np.ndarray
    Q_N: np.ndarray
    R_N: np.ndarray

    @classmethod
    def build(cls, source, target, k: int, samples: int = 500, seed: int = 0) -> SampledPair:
        """Sample both shapes (Euclidean farthest points, seeds ``seed`` and ``seed + 1``) and factor."""
        from .geometry import farthest_point_sampling

        evals_M, full_M = source.eigenbasis(k)
        evals_N, full_N = target.eigenbasis(k)
        idx_M = farthest_point_sampling(source.vertices, samples, seed)
        idx_N = farthest_point_sampling(target.vertices, samples, seed + 1)
        phi_M, phi_N = np.ascontiguousarray(full_M[idx_M]), np.ascontiguousarray(full_N[idx_N])
        Q, R = np.linalg.qr(phi_N)
        return cls(source, target, evals_M, evals_N, phi_M, phi_N, idx_M, idx_N, Q, R)

    @property
    def k(self) -> int:
        """Largest basis size available."""
        return self.phi_M.shape[1]

    def match(self, C: np.ndarray) -> np.ndarray:
        """Sampled pointwise map ``q (s_N,)`` from ``C (k_N, k_M)`` by ZoomOut's (adjoint) nearest neighbour."""
        kN, kM = C.shape
        return nearest_neighbors(self.phi_N[:, :kN], self.phi_M[:, :kM] @ C.T, threads=1)

    def fmap(self, q: np.ndarray, k: int) -> np.ndarray:
        """Least-squares ``C (k, k)`` of the sampled map ``q``: ``argmin_C ||Phi_N[:, :k] C - Phi_M[q, :k]||``."""
        from scipy.linalg import solve_triangular

        rhs = self.Q_N[:, :k].T @ self.phi_M[q, :k]
        return solve_triangular(self.R_N[:k, :k], rhs, check_finite=False)

    def fmap_many(self, qs: list[np.ndarray], k: int) -> list[np.ndarray]:
        """:meth:`fmap` of several sampled maps with one triangular solve."""
        from scipy.linalg import solve_triangular

        if not qs:
            return []
        Qt = self.Q_N[:, :k].T
        rhs = np.hstack([Qt @ self.phi_M[q, :k] for q in qs])
        X = solve_triangular(self.R_N[:k, :k], rhs, check_finite=False)
        return [X[:, i * k:(i + 1) * k] for i in range(len(qs))]

    def dense(self, C: np.ndarray) -> np.ndarray:
        """Dense pointwise map over every target vertex from ``C`` (adjoint nearest neighbour)."""
        kN, kM = C.shape
        full_M = self.source.eigenbasis(kM)[1]
        full_N = self.target.eigenbasis(kN)[1]
        return nearest_neighbors(full_N[:, :kN], full_M[:, :kM] @ C.T)


def coarse_zoomout(pair: SampledPair, C: np.ndarray, k_end: int, k_step: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A few ZoomOut steps on the samples from ``C (k0, k0)`` up to ``k_end``; returns ``(C_end, q)``.

    ``q`` is the sampled map recovered from ``C_end`` (target sample -> source sample).
    """
    k0 = min(C.shape)
    C = np.asarray(C, float)[:k0, :k0]
    q = pair.match(C)
    for k in list(range(k0 + k_step, k_end, k_step)) + ([k_end] if k_end > k0 else []):
        C = pair.fmap(q, k)
        q = pair.match(C)
    return C, q


def sign_hypotheses(k: int, free: int | None = None) -> list[np.ndarray]:
    """All diagonal ``k x k`` maps ``diag(1, s_2, ..., s_k)`` with signs ``s_i = +-1`` (``2^(k-1)``).

    The constant eigenfunction keeps its sign. Low Laplace-Beltrami eigenfunctions of near-isometric
    shapes correspond one to one up to sign while their eigenvalues are well separated (on FAUST_r
    training pairs the first six did on all 120 pairs; the 7th/8th swapped on 45).
    """
    free = k - 1 if free is None else free
    out = []
    for signs in itertools.product((1.0, -1.0), repeat=free):
        d = np.ones(k)
        d[1 : 1 + free] = signs
        out.append(np.diag(d))
    return out


@dataclass
class Candidate:
    """One initial hypothesis: its map ``C0 (k, k)``, the coarse refined ``C (k_end, k_end)`` and scores."""

    label: str
    C0: np.ndarray
    C: np.ndarray | None = None
    q: np.ndarray | None = None
    signs: tuple[int, ...] | None = None
    scores: dict | None = None
    score: float = float("nan")

    def summary(self) -> dict:
        """JSON-ready description (label, signs, scores, combined score)."""
        out = {"label": self.label, "score": float(self.score)}
        if self.signs is not None:
            out["signs"] = list(self.signs)
        out.update({k: float(v) for k, v in (self.scores or {}).items()})
        return out


def ordered_sign_vectors(reference: np.ndarray, count: int) -> list[tuple[int, ...]]:
    """``count`` sign vectors for the first eigenfunctions, nearest (Hamming) to ``reference`` first.

    ``reference`` holds the signs the plain descriptor fit chose (its first entry, the constant
    eigenfunction, is fixed to +1). The vector length is the smallest ``K`` with ``2^(K-1) >= count``;
    ties are broken by flipping higher eigenfunctions first (lower ones are usually better
    determined by the descriptors). Deterministic.
    """
    count = max(1, int(count))
    free = max(1, int(np.ceil(np.log2(count))))
    ref = np.ones(free + 1, dtype=int)
    r = np.sign(np.asarray(reference, float)[: free + 1]).astype(int)
    ref[1 : len(r)] = np.where(r[1:] == 0, 1, r[1:])
    options = []
    for flips in itertools.product((0, 1), repeat=free):
        f = np.array((0, *flips))
        # Hamming weight, then prefer flips of higher eigenfunctions (reverse lexicographic order)
        key = (int(f.sum()), tuple(-f[::-1]))
        options.append((key, tuple(int(x) for x in np.where(f == 1, -ref, ref))))
    options.sort()
    return [s for _, s in options[:count]]


def coarse_rank(candidates: list[Candidate], min_orientation: float = 0.6, landmark_weight: float | None = None,
                landmark_tolerance: float | None = None, band_tolerance: float | None = None) -> np.ndarray:
    """Stage-1 score of every candidate (lower is better), from its coarse scores.

    The sum of ZoomOut's embedding residual and the Laplacian-commutativity residual, each divided
    by its median over the candidates; candidates whose orientation score is below
    ``min_orientation`` (mirror images) rank after all others.

    When the candidates carry a ``landmarks`` score (the user gave landmarks,
    :func:`corrkit.map_scores.landmark_residuals`), a candidate whose residual ``r`` exceeds
    ``(1 + landmark_tolerance)`` times the smallest one ``r_min`` gets
    ``landmark_weight * (r - (1 + landmark_tolerance) r_min) / median(r)`` added: candidates that
    agree with the landmarks about as well as the best keep the landmark-free order among
    themselves (their residuals differ by noise only), the others are pushed back in proportion.
    Defaults: :data:`LANDMARK_WEIGHT`, :data:`LANDMARK_TOLERANCE`. Without that score the rank is
    the landmark-free one, unchanged. (A hard gate on the residual lost on training,
    ``benchmarks/search_landmarks_study.py``.)

    When the candidates carry a ``wks_band`` score (:func:`corrkit.map_scores.band_residual`), it
    breaks near-ties: among the candidates whose rank is within ``band_tolerance`` (default
    :data:`WKS_BAND_TOLERANCE`) of the best one, the lowest band residual wins. Their ranks become
    ``v_min (1 + band_tolerance * r / r_max)`` (``r`` their band residuals, ``r_max`` the largest
    among them), so they keep their place before every other candidate and the order among them
    is the band's. It tells a correct map from the orientation-preserving left-right swap (a turn)
    that the low-frequency residuals rank alike; applied to all candidates it also picks scrambled
    maps, so it only decides among near-equals (docs/studies/auto_search.md). When the best candidate's
    band residual is below :data:`WKS_BAND_FLOOR` (an isometric copy: what is left is the samples'
    noise, and a symmetric shape's symmetries tie with it), the rank is left as it is.
    """
    emb = np.array([c.scores["embedding"] for c in candidates], float)
    lap = np.array([c.scores["laplacian"] for c in candidates], float)
    ori = np.array([c.scores["orientation"] for c in candidates], float)
    value = emb / max(float(np.median(emb)), 1e-300) + lap / max(float(np.median(lap)), 1e-300)
    ok = ori >= min_orientation
    if ok.any():
        value = np.where(ok, value, value + np.abs(value).max() + 1.0)
    if all("landmarks" in c.scores for c in candidates):
        weight = LANDMARK_WEIGHT if landmark_weight is None else landmark_weight
        tol = LANDMARK_TOLERANCE if landmark_tolerance is None else landmark_tolerance
        res = np.array([c.scores["landmarks"] for c in candidates], float)
        excess = np.maximum(res - (1.0 + tol) * res.min(), 0.0)
        value = value + weight * excess / max(float(np.median(res)), 1e-300)
    band = np.array([c.scores.get("wks_band", np.nan) for c in candidates], float)
    # a best map that keeps the band at the samples' noise level (an isometric copy) needs no tie-break
    if not np.isnan(band).any() and band[int(np.argmin(value))] >= WKS_BAND_FLOOR:
        tol = WKS_BAND_TOLERANCE if band_tolerance is None else band_tolerance
        v_min = float(value.min())
        near = value <= v_min * (1.0 + tol)
        r_max = max(float(band[near].max()), 1e-300)
        value = np.where(near, v_min * (1.0 + tol * band / r_max), value)
    return value


def distinct_best(candidates: list[Candidate], count: int, value=None) -> list[int]:
    """Indices of the ``count`` best candidates with distinct sampled maps ``q``, best first.

    ``value`` (lower is better; default the candidates' ``score``); ties keep the candidates' order.
    """
    value = np.array([c.score for c in candidates] if value is None else value, float)
    seen: set[bytes] = set()
    out: list[int] = []
    for i in np.argsort(value, kind="stable"):
        key = candidates[i].q.tobytes()
        if key not in seen:
            seen.add(key)
            out.append(int(i))
            if len(out) == count:
                break
    return out


def twist_rerank(source, target, candidates: list[Candidate], seed: int = 0, weight: float | None = None,
                 finalists: int | None = None, samples: int | None = None) -> int:
    """Re-rank the best distinct candidates by how much their coarse maps twist; returns the new best.

    After :func:`select`: the ``finalists`` (default :data:`TWIST_FINALISTS`) best candidates with
    distinct sampled maps are re-sampled on ``samples`` (:data:`TWIST_SAMPLES`) farthest-point
    samples per shape (seeds ``seed``, ``seed + 1``; their coarse ``C``, adjoint nearest neighbour)
    and scored by :func:`corrkit.map_scores.twist_score`; each gets ``weight`` (:data:`TWIST_WEIGHT`)
    times its twist over the finalists' median added to its ``score``, every other candidate the
    largest such term (its rank is no better than a finalist's, so it stays behind). Candidates
    sharing a sampled map share the score; it is recorded as ``scores["twist"]``.

    Why: the left-right swaps of a human body that the search still chose were 180-degree turns
    (torso and legs turned, feet and face held by the descriptors). They keep the orientation and
    rank like the right map on the low-frequency scores; they twist at the ankles and neck, which
    500 samples do not resolve and 2000 do (docs/studies/auto_search.md). Nothing is done when the best
    candidate's WKS band residual is below :data:`WKS_BAND_FLOOR` (an isometric copy, where a
    symmetric shape's symmetries tie with the identity).
    """
    from .map_scores import twist_score

    weight = TWIST_WEIGHT if weight is None else weight
    finalists = TWIST_FINALISTS if finalists is None else finalists
    samples = TWIST_SAMPLES if samples is None else samples
    value = np.array([c.score for c in candidates], float)
    best = int(np.argmin(value))  # the first of equal lowest, as select() picks
    band = candidates[best].scores.get("wks_band")
    if weight <= 0 or finalists < 2 or (band is not None and band < WKS_BAND_FLOOR):
        return best
    top = {candidates[i].q.tobytes(): i for i in distinct_best(candidates, finalists, value)}
    if len(top) < 2:
        return best
    k = min(candidates[best].C.shape)
    n = min(samples, source.n_vertices, target.n_vertices)
    dense = SampledPair.build(source, target, k, n, seed)
    twist = {}
    for key, i in top.items():
        checkpoint()  # between finalists (cancel)
        twist[key] = twist_score(dense, dense.match(candidates[i].C))
    med = max(float(np.median(list(twist.values()))), 1e-12)
    last = weight * max(twist.values()) / med
    for c, v in zip(candidates, value, strict=True):
        t = twist.get(c.q.tobytes())
        if t is not None:
            c.scores["twist"] = t
        c.score = float(v + (weight * t / med if t is not None else last))
    return int(np.argmin([c.score for c in candidates]))


def probe_map(source, target, C0: np.ndarray, seed: int = 0, probe: tuple[str, dict] | None = None) -> np.ndarray:
    """The dense map ``(n_target,)`` the probe refiner (:data:`CONFIDENCE_PROBE`) reaches from ``C0``.

    The registry's refiner with the probe's parameters (and ``seed`` for its samples), through
    :func:`corrkit.pipeline.refine`: the same map the product's IFM* gives from that hypothesis.
    Its basis grows up to the refiner's ``k_max`` (100) or the eigenpairs both shapes already hold,
    whichever is fewer (the descriptors' 100 by default): the probe never costs a new eigensolve.
    The pair is refined as complete, as the search matched it (``partial`` decided: None).
    """
    from .maps import InitialMap
    from .pipeline import refine
    from .registry import registry

    name, params = CONFIDENCE_PROBE if probe is None else probe
    params = {**params, "seed": seed}
    if params.get("samples") is not None:  # a small mesh: all its vertices, without the refiner's warning
        params["samples"] = min(int(params["samples"]), source.n_vertices, target.n_vertices)
    k_max = registry().get("refiner", name).resolve(params).get("k_max")
    if k_max is not None:
        held = min(source.eigenpairs_in_memory, target.eigenpairs_in_memory)
        params["k_max"] = max(2, min(int(k_max), held))
    state = None
    # the search matches the pair as complete (a partial pair gets the partial start instead), so the
    # probe must too: an undecided start would let the refiner's partial="auto" re-detect a part the
    # user switched off (partial="off") and hand back a map of the part's convention
    start = InitialMap(np.asarray(C0, float), info={"partial": None})
    for state in refine(source, target, start, name, params):  # noqa: B007
        checkpoint()  # between the probe's IFM* steps (cancel)
    return np.asarray(state.p2p)


def confidence_rerank(source, target, candidates: list[Candidate], best: int, seed: int = 0,
                      finalists: int | None = None, threshold: float | None = None) -> tuple[int, dict]:
    """Refine the best distinct finalists by the probe and keep the map the confidence model trusts most.

    After :func:`twist_rerank`: the winner ``best`` is refined by :func:`probe_map` from its ``C0``
    and scored by :func:`corrkit.map_scores.probe_confidence` (the mean confidence of the
    correction loop's model over the target, without its geodesic term). When that is below
    ``threshold`` (default :data:`CONFIDENCE_THRESHOLD`), the next distinct candidates by ``score``,
    up to ``finalists`` (default :data:`CONFIDENCE_FINALISTS`) in all, are refined and scored too,
    and the most confident one wins (ties: the earlier). Candidates sharing a sampled map share the
    value, recorded as ``scores["confidence"]``. Returns ``(new best, record)``; the record lists
    the refined candidates' indices and values and whether the runner-up was refined. Fewer than 2
    finalists: nothing is done.

    Why: a scrambled or mirrored map that the coarse scores rank first keeps its errors through the
    refinement, and the refined map shows them (flipped one-rings, a functional map that does not
    explain the pointwise one); the right basin refines into a smooth map. On FAUST_r training
    pairs the refined maps' confidence told right from wrong with AUROC 0.975, the coarse maps' did
    not (docs/studies/auto10.md).
    """
    from .errors import DegenerateMapError
    from .map_scores import probe_confidence

    finalists = CONFIDENCE_FINALISTS if finalists is None else int(finalists)
    threshold = CONFIDENCE_THRESHOLD if threshold is None else float(threshold)
    record: dict = {"refined": [], "confidence": [], "rescue": False}
    if finalists < 2:
        return best, record
    order = [best] + [i for i in distinct_best(candidates, finalists + 1)
                      if candidates[i].q.tobytes() != candidates[best].q.tobytes()]
    values: list[float] = []
    for r, i in enumerate(order[:finalists]):
        if r == 1:
            if values[0] >= threshold:
                break
            record["rescue"] = True
        checkpoint("hypothesis search: confidence check" + (" of the runner-up" if r else ""))
        try:
            values.append(probe_confidence(source, target, probe_map(source, target, candidates[i].C0, seed)))
        except DegenerateMapError:  # a probe that collapsed is the least trusted; the refiner reports its own
            values.append(0.0)
        key = candidates[i].q.tobytes()
        for c in candidates:
            if c.q.tobytes() == key:
                c.scores["confidence"] = values[-1]
    record["refined"] = [int(i) for i in order[:len(values)]]
    record["confidence"] = [float(v) for v in values]
    return record["refined"][int(np.argmax(values))], record


def refine_candidates(pair: SampledPair, geom, candidates: list[Candidate], k_end: int, k_step: int,
                      landmarks=None, band=None) -> None:
    """Coarse ZoomOut (:func:`coarse_zoomout`) and the scores of :func:`corrkit.map_scores.ranking_scores`, in place.

    ``landmarks`` (a :class:`corrkit.map_scores.LandmarkGeometry` or None) adds the landmark score,
    ``band`` (a :class:`corrkit.map_scores.DescriptorBand` or None) the WKS band residual.

    Candidates whose sampled maps coincide after a step share the rest of their refinement (the
    next functional map depends only on the sampled map), so hypotheses that fall into the same
    basin cost one refinement; the least-squares maps of one step are solved together.
    """
    from .map_scores import ranking_scores

    if not candidates:
        return
    k0 = min(min(c.C0.shape) for c in candidates)
    Cs = [np.asarray(c.C0, float)[:k0, :k0] for c in candidates]
    qs = [pair.match(C) for C in Cs]
    for k in list(range(k0 + k_step, k_end, k_step)) + ([k_end] if k_end > k0 else []):
        checkpoint()  # between coarse ZoomOut steps (cancel)
        groups: dict[bytes, list[int]] = {}
        for i, q in enumerate(qs):
            groups.setdefault(q.tobytes(), []).append(i)
        members = list(groups.values())
        new_C = pair.fmap_many([qs[idx[0]] for idx in members], k)
        for idx, C in zip(members, new_C, strict=True):
            q = pair.match(C)
            for i in idx:
                Cs[i], qs[i] = C, q
    scored: dict[bytes, dict] = {}
    for c, C, q in zip(candidates, Cs, qs, strict=True):
        key = q.tobytes()
        if key not in scored:
            checkpoint()  # between candidates' scores (cancel)
            scored[key] = ranking_scores(pair, geom, C, q, landmarks, band)
        c.C, c.q, c.scores = C, q, dict(scored[key])


def select(candidates: list[Candidate], min_orientation: float = 0.6, **rule) -> int:
    """Index of the best candidate by :func:`coarse_rank` (ties: the first); sets ``score``.

    ``rule``: ``landmark_weight``, ``landmark_tolerance``, ``band_tolerance`` of :func:`coarse_rank`.
    """
    scores = coarse_rank(candidates, min_orientation, **rule)
    for c, v in zip(candidates, scores, strict=True):
        c.score = float(v)
    return int(np.argmin(scores))


# Defaults chosen on FAUST_r training pairs (docs/auto_search.md).
SEARCH_SAMPLES = 500  # farthest-point samples per shape for the coarse refinements
SEARCH_K_END = 50  # coarse ZoomOut from the initial size up to this basis size ...
SEARCH_K_STEP = 5  # ... in steps of this size
PRIOR_WEIGHT = 10.0  # weight of the sign prior on the first eigenfunctions' columns
MIN_ORIENTATION = 0.6  # candidates below this orientation score are mirror images
LANDMARK_WEIGHT = 1.0  # weight of the landmark residual's excess (over its median) in the rank, with landmarks
LANDMARK_TOLERANCE = 0.1  # residuals within (1 + this) x the smallest count as agreeing (no penalty)
WKS_BAND_TOLERANCE = 0.05  # within (1 + this) x the best rank, the lowest WKS band residual wins; 0 = not computed
WKS_BAND_FLOOR = 0.01  # ... unless the best candidate's band residual is below this (noise: an isometric copy)
WKS_BAND = (20, 40)  # the middle third of 60 WKS energies (map_scores.DescriptorBand) ...
WKS_BAND_EIGENPAIRS = 100  # ... on at most this many eigenpairs (those in memory; at least the search's k_end)
TWIST_WEIGHT = 2.0  # without landmarks: the finalists' twist (over its median) is added to their rank with this weight
TWIST_FINALISTS = 3  # ... for the best this many distinct candidates (fewer than 2: no twist)
TWIST_SAMPLES = 2000  # ... measured on this many farthest-point samples per shape
CONFIDENCE_FINALISTS = 2  # without landmarks: refine up to this many distinct finalists by the probe ...
CONFIDENCE_THRESHOLD = 0.8  # ... the runner-up only when the winner's mean confidence is below this ...
CONFIDENCE_PROBE = ("ifm", {"samples": 500})  # ... with this refiner (IFM*), and keep the most confident map


def search_hypotheses(source, target, fit: DescriptorFit, variant: dict, hypotheses: int = 32,
                      samples: int = SEARCH_SAMPLES, seed: int = 0, k_end: int = SEARCH_K_END,
                      k_step: int = SEARCH_K_STEP, w_prior: float = PRIOR_WEIGHT,
                      min_orientation: float = MIN_ORIENTATION,
                      landmarks: np.ndarray | None = None, confidence_finalists: int | None = None,
                      info: dict | None = None, extra: list[tuple[str, np.ndarray]] | None = None,
                      escalate_below: float | None = None, alternative_fit=None
                      ) -> tuple[int, list[Candidate], dict]:
    """Generate, coarsely refine and rank the initial hypotheses of one pair.

    Candidates: the plain descriptor fit (``fit`` solved with the weights in ``variant``) and
    ``hypotheses`` fits with a prior on the signs of the first eigenfunctions (the sign vectors
    nearest to the plain fit's own signs first, :func:`ordered_sign_vectors`). Each is refined by
    coarse ZoomOut on ``samples`` farthest-point samples up to ``k_end`` and ranked by
    :func:`coarse_rank`; without landmarks the best few are then re-ranked by how much their maps
    twist (:func:`twist_rerank`, on denser samples), and the winner (with the runner-up when the
    winner's refined map is not confident) is refined by IFM* and the most confident refined map
    kept (:func:`confidence_rerank`, ``confidence_finalists``; its record goes to
    ``info["confidence"]`` when ``info`` is a dict). ``landmarks`` ``(l, 2)`` ``[source, target]``
    (the user's, or None): each candidate is also scored by how far its coarse map sends every
    target landmark from its source landmark, and the rank takes that into account. Returns
    ``(index of the best, candidates, timings)``. Deterministic for a given ``seed`` (the samples'
    seed). ``extra``: more ``(label, C0)`` candidates, appended after the fits and ranked with them
    (:func:`extra_candidates`; a re-match passes the previous map's functional map).
    ``escalate_below`` (None: :data:`corrkit.escalation.ESCALATE_BELOW`; 0: off) and
    ``alternative_fit`` (a callable giving another descriptor's fit, or None): when the kept map's
    confidence is below that, more hypotheses are probed (:func:`corrkit.escalation.escalate`).
    """
    from .threads import blas_threads

    with blas_threads(1):  # 900 x 900 systems and 500-sample products: oversubscribed threads cost 10x
        return _search(source, target, fit, variant, hypotheses, samples, seed, k_end, k_step, w_prior,
                       min_orientation, landmarks, confidence_finalists, info, extra, escalate_below, alternative_fit)


def extra_candidates(extra: list[tuple[str, np.ndarray]] | None, k: int) -> list[Candidate]:
    """Candidates from given ``(label, C0)`` maps, each truncated (or zero-padded) to ``k x k``.

    A re-match after a landmark edit offers the previous result's functional map this way, so a
    map the new landmark does not contradict can win against a re-fit that a few landmarks cannot
    tell from its mirror image (docs/studies/rematch11.md).
    """
    from .maps import resize_fmap

    return [Candidate(str(label), resize_fmap(np.asarray(C0, float), k, k)) for label, C0 in (extra or ())]


def _search(source, target, fit, variant, hypotheses, samples, seed, k_end, k_step, w_prior, min_orientation,
            landmarks=None, confidence_finalists=None, info=None, extra=None, escalate_below=None,
            alternative_fit=None):
    """:func:`search_hypotheses` on one BLAS thread."""
    import time

    from .map_scores import DescriptorBand, LandmarkGeometry, SampleGeometry

    t0 = time.perf_counter()
    checkpoint("hypothesis search: fits")
    k = fit.k
    C_fit = fit.solve(**variant)
    candidates = [Candidate("fit", C_fit)]
    free = min(int(np.ceil(np.log2(max(hypotheses, 2)))), k - 1)
    count = min(int(hypotheses), 2**free)
    sign_vectors = ordered_sign_vectors(np.diag(C_fit)[: free + 1], count)
    fits = fit.solve_signs(sign_vectors, free + 1, w_prior, **variant)
    for signs, C0 in zip(sign_vectors, fits, strict=True):
        label = "signs " + "".join("+" if s > 0 else "-" for s in signs[1:])
        candidates.append(Candidate(label, C0, signs=signs))
    candidates += extra_candidates(extra, k)
    t_fit = time.perf_counter() - t0
    checkpoint(f"hypothesis search: coarse refinement of {len(candidates)} candidates")
    t = time.perf_counter()
    k_end = max(k, int(k_end))
    pair = SampledPair.build(source, target, k_end, samples, seed)
    k_end = min(k_end, pair.k)  # a mesh of fewer vertices holds fewer eigenpairs than asked for
    geom = SampleGeometry.build(pair, distances=False)
    lm = None if landmarks is None or not len(landmarks) else LandmarkGeometry.build(pair, landmarks)
    # without landmarks only: the landmark term was chosen without it (benchmarks/search_landmarks_study.py)
    band = None
    if WKS_BAND_TOLERANCE > 0 and lm is None:
        # the eigenpairs the shapes already hold (the descriptors' 100 by default), never a new solve
        held = min(source.eigenpairs_in_memory, target.eigenpairs_in_memory)
        band = DescriptorBand.build(pair, k=min(WKS_BAND_EIGENPAIRS, max(pair.k, held)), band=WKS_BAND)
    refine_candidates(pair, geom, candidates, k_end, k_step, lm, band)
    best = select(candidates, min_orientation)
    timings = {"fits": t_fit, "coarse": time.perf_counter() - t}
    if lm is None:  # chosen without landmarks, like the band
        checkpoint("hypothesis search: twist of the finalists")
        t = time.perf_counter()
        best = twist_rerank(source, target, candidates, seed)
        timings["twist"] = time.perf_counter() - t
        t = time.perf_counter()
        best, record = confidence_rerank(source, target, candidates, best, seed, confidence_finalists)
        if record["refined"]:  # fewer than 2 finalists: the stage is off
            timings["confidence"] = time.perf_counter() - t
            if escalate_below is None or escalate_below > 0:  # only below it (corrkit.escalation)
                from .escalation import ESCALATE_BELOW, escalate

                t = time.perf_counter()
                inner = {"hypotheses": hypotheses, "samples": samples, "k_end": k_end, "k_step": k_step,
                         "w_prior": w_prior, "min_orientation": min_orientation,
                         "confidence_finalists": confidence_finalists}
                best = escalate(source, target, fit, variant, candidates, best, record, seed,
                                lambda new: refine_candidates(pair, geom, new, k_end, k_step, None, band),
                                ESCALATE_BELOW if escalate_below is None else escalate_below, alternative_fit, inner)
                if "escalation" in record:
                    timings["escalation"] = time.perf_counter() - t
            if info is not None:
                info["confidence"] = record
    return best, candidates, timings


def format_search(search: dict) -> str:
    """The candidates of a search record (``InitialMap.info["search"]``) as a text table, best marked."""
    with_lm = all("landmarks" in c for c in search["candidates"])
    with_tw = any("twist" in c for c in search["candidates"])  # the finalists of the twist re-ranking
    with_cf = any("confidence" in c for c in search["candidates"])  # those refined by the confidence probe
    lines = [f"hypothesis search: {len(search['candidates'])} candidates, selected {search['label']!r} "
             f"(" + ", ".join(f"{k} {v:.2f}s" for k, v in search.get("timings", {}).items()) + ")"
             + (f", {search.get('n_landmarks', '?')} landmarks" if with_lm else ""),
             f"  {'candidate':<14} {'score':>7} {'embedding':>10} {'laplacian':>9} {'orient.':>7} {'coverage':>8}"
             + (f" {'landmarks':>9}" if with_lm else "") + (f" {'twist':>6}" if with_tw else "")
             + (f" {'confid.':>7}" if with_cf else "")]
    for i, c in enumerate(search["candidates"]):
        mark = "*" if i == search["selected"] else " "
        lines.append(f"{mark} {c['label']:<14} {c['score']:7.3f} {c['embedding']:10.3f} {c['laplacian']:9.4f} "
                     f"{c['orientation']:7.2f} {c['coverage']:8.2f}" + (f" {c['landmarks']:9.3f}" if with_lm else "")
                     + ((f" {c['twist']:6.1f}" if "twist" in c else f" {'':6}") if with_tw else "")
                     + ((f" {c['confidence']:7.3f}" if "confidence" in c else f" {'':7}") if with_cf else ""))
    return "\n".join(lines)
