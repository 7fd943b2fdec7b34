"""Eigenbases of a pair on farthest-point samples, and the coarse ZoomOut the hypothesis search runs on them.

The search (:mod:`corrkit.hypotheses`) refines every candidate by a few ZoomOut steps on a few
hundred samples per shape, so a hypothesis costs triangular solves and nearest-neighbour queries on
small arrays. :class:`SampledPair` holds the sampled eigenbases, :func:`coarse_zoomout` refines one
functional map, :func:`refine_candidates` refines and scores a list of candidates, sharing the work of
those that fall into the same basin.

Conventions (corrkit.maps): M = source, N = target; a pointwise map over the target ``q[a]`` gives
the source sample matched to target sample ``a``; ``C`` is ``(k_N, k_M)`` and carries source
coefficients to target coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .cancel import checkpoint
from .maps import nearest_neighbors

if TYPE_CHECKING:
    from .hypotheses import Candidate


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
