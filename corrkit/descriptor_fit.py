"""The descriptor-fit problem of the initial functional map, built once and solved for many variants.

The hypothesis search (:mod:`corrkit.hypotheses`) solves the same quadratic problem as
:func:`corrkit.initial.descriptor_fmap` with the orientation term on, off or flipped and with sign
priors on the first eigenfunctions; this class holds the operators so each variant costs one solve.

Conventions (corrkit.maps): M = source, N = target; ``C`` is ``(k_N, k_M)`` and carries source
coefficients to target coefficients.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .shape import Shape


class DescriptorFit:
    """The quadratic descriptor-fit problem of :func:`corrkit.initial.descriptor_fmap`, built once.

    Holds the descriptor coefficients and the commutativity / orientation operator stacks, so
    variants (orientation term on, off or with its sign flipped; other weights; a prior on the
    signs of the first eigenfunctions) cost one ``k^2`` linear system each, and variants sharing a
    system (different sign priors) share one factorisation.
    """

    def __init__(self, terms):
        """From :class:`corrkit.initial.FitTerms` (see :meth:`build`)."""
        self.terms = terms
        self.k = terms.coef_M.shape[0]
        self.evals_M, self.evals_N = terms.evals_M, terms.evals_N
        self.coef_M, self.coef_N = terms.coef_M, terms.coef_N
        self.comm_M, self.comm_N = terms.comm_M, terms.comm_N
        self.orient_M, self.orient_N = terms.orient_M, terms.orient_N
        self._systems: dict = {}
        self._factors: dict = {}

    @classmethod
    def build(cls, source: Shape, target: Shape, landmarks: np.ndarray | None = None, k: int = 30,
              descriptor: str = "wks", values: dict | None = None, orientation: bool = True) -> DescriptorFit:
        """Descriptors and operators of the pair (:func:`corrkit.initial.fit_terms`)."""
        from .initial import fit_terms

        return cls(fit_terms(source, target, landmarks, k, descriptor, values or {}, True, orientation))

    def normal_equations(self, w_desc: float = 1.0, w_lap: float = 1e-2, w_comm: float = 1.0,
                         w_orient: float = 1.0, orient_sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(H, rhs)`` of one variant without a prior (:func:`corrkit.fmap.functional_map_system`), cached.

        ``orient_sign=-1`` flips the orientation term (it then prefers orientation-reversing maps:
        the symmetric counterpart).
        """
        from .fmap import functional_map_system

        key = (w_desc, w_lap, w_comm, w_orient, orient_sign)
        if key not in self._systems:
            use_orient = self.orient_M is not None and w_orient > 0
            use_comm = self.comm_M is not None and w_comm > 0
            self._systems[key] = functional_map_system(
                self.evals_M, self.evals_N, self.coef_M, self.coef_N, self.comm_M if use_comm else None,
                self.comm_N if use_comm else None,
                self.orient_M if use_orient else None, None if not use_orient else orient_sign * self.orient_N,
                w_desc=w_desc, w_lap=w_lap, w_comm=w_comm if use_comm else 0.0,
                w_orient=w_orient if use_orient else 0.0)
        return self._systems[key]

    def _prior_factor(self, prior_k: int, w_prior: float, **variant):
        """Cholesky factor of the normal matrix plus ``w_prior`` on the first ``prior_k`` columns' diagonal."""
        from scipy.linalg import cho_factor

        key = (tuple(sorted(variant.items())), prior_k, w_prior)
        if key not in self._factors:
            H = self.normal_equations(**variant)[0].copy()
            k = self.k
            for c in range(prior_k):
                H[np.arange(k) + k * c, np.arange(k) + k * c] += w_prior
            self._factors[key] = cho_factor(H, check_finite=False)
        return self._factors[key]

    def solve(self, signs: np.ndarray | None = None, prior_k: int = 0, w_prior: float = 0.0,
              **variant: Any) -> np.ndarray:
        """``C (k, k)`` of one variant (keyword arguments of :meth:`normal_equations`).

        Without a prior this is exactly :func:`corrkit.fmap.fit_functional_map` (the same system and
        solver). ``prior_k, w_prior`` add ``w_prior ||C e_i - s_i e_i||^2`` for the first ``prior_k``
        columns, with the signs ``s = signs``.
        """
        if not (prior_k and w_prior > 0):
            H, rhs = self.normal_equations(**variant)
            return np.linalg.solve(H, rhs).reshape(self.k, self.k, order="F")
        return self.solve_signs([signs], prior_k, w_prior, **variant)[0]

    def solve_signs(self, signs: list, prior_k: int, w_prior: float, **variant: Any) -> list[np.ndarray]:
        """:meth:`solve` for several sign vectors at once (one factorisation, one multi-column solve)."""
        from scipy.linalg import cho_solve

        factor = self._prior_factor(prior_k, w_prior, **variant)
        rhs = np.repeat(self.normal_equations(**variant)[1][:, None], len(signs), axis=1)
        for col, sv in enumerate(signs):
            idx = np.arange(len(sv))
            rhs[idx + self.k * idx, col] += w_prior * np.asarray(sv, float)
        X = cho_solve(factor, rhs, check_finite=False)
        return [X[:, col].reshape(self.k, self.k, order="F") for col in range(len(signs))]

    def energies(self, C: np.ndarray) -> dict[str, float]:
        """The terms of the fit's energy at ``C`` (truncated or zero-padded to ``k x k``), unweighted.

        ``desc`` = ``||C B_M - B_N||^2 / ||B_N||^2``; ``comm`` and ``orient`` the commutator sums
        divided by ``||C||^2``; ``orient_flip`` the orientation term with the target's sign flipped
        (it is smaller than ``orient`` for orientation-reversing maps); ``lap`` the normalised
        Laplacian-commutativity residual.
        """
        k = self.k
        Ck = np.zeros((k, k))
        kk = min(k, *C.shape)
        Ck[:kk, :kk] = C[:kk, :kk]
        norm = max(float((Ck**2).sum()), 1e-300)
        out = {"desc": float(((Ck @ self.coef_M - self.coef_N) ** 2).sum() / max((self.coef_N**2).sum(), 1e-300))}
        if self.comm_M is not None:
            out["comm"] = float(((Ck @ self.comm_M - self.comm_N @ Ck) ** 2).sum() / norm)
        if self.orient_M is not None:
            CO, OC = Ck @ self.orient_M, self.orient_N @ Ck
            out["orient"] = float(((CO - OC) ** 2).sum() / norm)
            out["orient_flip"] = float(((CO + OC) ** 2).sum() / norm)
        scale = max(float(self.evals_N[:k].max()), 1e-12)
        R = Ck * (self.evals_M[None, :k] - self.evals_N[:k, None]) / scale
        out["lap"] = float((R**2).sum() / norm)
        return out
