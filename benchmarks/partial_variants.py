"""Refiner variants for partial pairs that lost on training cuts (issue 14), kept here for the study.

- **Unbalanced (KL-relaxed) Sinkhorn marginals** (Chizat, Peyré, Schmitzer, Vialard, "Scaling
  algorithms for unbalanced optimal transport problems", Math. Comp. 2018, Algorithm 2): the full
  shape's marginal (the part indicator) becomes a KL penalty of weight ``rho``, so a wrongly sized
  indicator bends the plan less. Implemented here in the log domain (:func:`unbalanced_sinkhorn`),
  because POT (``ot.unbalanced``) is not installed and would be a dependency for one loop; the
  updates are ``u = t_a (log a - LSE(log K + v))``, ``v = t_b (log b - LSE(log K + u))`` with
  ``t = rho / (rho + eps)``.
- **The area ratio re-read off the current map** every ``reratio`` outer steps of IFM
  (:func:`corrkit.partial.map_area_ratio`, raised by the start's margin), which resizes the part
  indicator and the full shape's basis sizes of the steps left.

:func:`variant_ifm` runs partial-aware IFM with either, for a partial target or source; with
``relax=1`` and ``reratio=0`` it is the product's IFM state for state. Figures: docs/studies/point_clouds.md,
"Refiner variants for partial targets".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from corrkit.partial import Partiality
from corrkit.partial_refine import PartialWaveletLoop, partial_schedule
from corrkit.sinkhorn import SinkhornResult, SparseCost, _normalised, _segment_lse, knn_support
from corrkit.wavelet_loop import PointwiseSolver

#: How far below the start's ratio a re-read ratio may go (the full shape's eigenpairs are loaded
#: for it before the loop starts).
RERATIO_FLOOR = 0.8


def unbalanced_sinkhorn(support: SparseCost, a: np.ndarray | None = None, b: np.ndarray | None = None,
                        epsilon: float = 0.1, n_iter: int = 50, relax_a: float = 1.0,
                        relax_b: float = 1.0) -> SinkhornResult:
    """Sinkhorn scaling with KL-relaxed marginals, in the log domain (see the module docstring).

    ``relax_a``/``relax_b`` in (0, 1]: ``1`` keeps that marginal as a constraint (as
    :func:`corrkit.sinkhorn.sinkhorn`), towards ``0`` it is ignored and the plan tends to the
    kernel's nearest neighbours. ``epsilon`` is relative to the mean cost. The log domain keeps it
    stable for any exponent (a scaling form needs ``exp((t - 1) u)`` factors, which underflow).
    """
    ta, tb = float(relax_a), float(relax_b)
    if not (0.0 < ta <= 1.0 and 0.0 < tb <= 1.0):
        raise ValueError("relax_a and relax_b must be in (0, 1]")
    s = support
    a = _normalised(a, s.n)
    b = _normalised(b, s.m)
    covered = s.col_counts > 0
    scale = float(np.mean(s.cost))
    eps = float(epsilon) * (scale if scale > 0 else 1.0)
    logK = -s.cost / eps
    loga = np.log(a)
    logb = np.log(np.where(covered, b, 1.0))
    cstarts, ccounts = s.col_starts[covered], s.col_counts[covered]
    logK_c = logK[s.col_order]
    rows_c = s.rows[s.col_order]
    u, v = np.zeros(s.n), np.zeros(s.m)
    for _ in range(int(n_iter)):
        u = ta * (loga - _segment_lse(logK + v[s.cols], s.row_starts, s.row_counts))
        v[covered] = tb * (logb[covered] - _segment_lse(logK_c + u[rows_c], cstarts, ccounts))
    rows = np.exp(u + _segment_lse(logK + v[s.cols], s.row_starts, s.row_counts))
    v[~covered] = -np.inf
    return SinkhornResult(s, logK, u, v, int(n_iter), float(np.abs(rows - a).sum()), eps)


@dataclasses.dataclass(frozen=True)
class RelaxedSolver(PointwiseSolver):
    """The fast Sinkhorn filter with KL-relaxed marginals (exponents ``relax_target``, ``relax_source``)."""

    relax_target: float = 1.0
    relax_source: float = 1.0

    def match(self, X, Y, a=None, b=None, candidates=None) -> np.ndarray:
        """As :meth:`corrkit.wavelet_loop.PointwiseSolver.match`, the Sinkhorn plan unbalanced."""
        if self.method == "nn" or (self.relax_target == 1.0 and self.relax_source == 1.0):
            return super().match(X, Y, a, b, candidates)
        support = knn_support(X, Y, self.knn, "uncovered", candidates)
        return unbalanced_sinkhorn(support, a, b, self.epsilon, self.iterations, self.relax_target,
                                   self.relax_source).p2p()


class VariantLoop(PartialWaveletLoop):
    """:class:`corrkit.partial_refine.PartialWaveletLoop` with ``relax`` and ``reratio`` (module docstring)."""

    def __init__(self, source, target, init, schedule, settings, partiality: Partiality, kM_all=None,
                 relax: float = 1.0, reratio: int = 0, upward: bool = False):
        if relax < 1.0:
            side = {"relax_source": relax} if partiality.side == "target" else {"relax_target": relax}
            solver = RelaxedSolver(**dataclasses.asdict(settings.solver), **side)
            settings = dataclasses.replace(settings, solver=solver)
        super().__init__(source, target, init, schedule, settings, partiality, kM_all)
        self.reratio, self.upward = int(reratio), bool(upward)
        self.ratio = self.first_ratio = partiality.ratio

    def __iter__(self) -> Iterator:
        for state in super().__iter__():
            state.info["partial_ratio"] = self.ratio
            yield state
            step = state.step
            if (self.reratio and 0 < step < len(self.schedule) and step % self.reratio == 0
                    and "smooth_step" not in state.info):
                self._reread_ratio(state, step)

    def _reread_ratio(self, state, step: int) -> None:
        """The ratio read off ``state``'s working map; the steps after ``step`` resized to it."""
        from corrkit.partial import map_area_ratio
        from corrkit.partial_init import RATIO_MARGIN

        p = self.bases.pair
        partiality = self.tracker.partiality
        part, full = partiality.split(self.source, self.target)
        sampled = self.bases.sampled
        p2p = np.asarray(state.info["p2p_samples"] if sampled else state.p2p, dtype=np.int64)
        if partiality.side == "target":  # rows are the part's vertices, p2p their full-shape matches
            part_idx = p.idx_N if sampled else np.arange(len(p2p))
            full_idx = p.idx_M[p2p] if sampled else p2p
        else:  # a partial source: the target vertices under the indicator and their source vertices
            rows = self.tracker.mask if not sampled else self.tracker.mask[p.idx_N]
            p2p = np.where(p2p < 0, 0, p2p)
            full_idx = (p.idx_N if sampled else np.arange(len(p2p)))[rows]
            part_idx = (p.idx_M[p2p] if sampled else p2p)[rows]
        ratio = float(min(map_area_ratio(part.shape, full.shape, part_idx, full_idx) * (1.0 + RATIO_MARGIN), 1.0))
        if self.upward:
            ratio = max(ratio, self.first_ratio)
        new = Partiality(partiality.side, ratio)
        self.ratio = ratio
        self.tracker.partiality = new
        self.tracker.indicator.ratio = ratio
        loaded_N, loaded_M = len(p.evals_N), len(p.evals_M)
        for at in range(step, len(self.schedule)):  # the list the loop reads its next sizes from
            kN, kM = self.schedule[at]
            nN, nM = new.sizes(kM if partiality.side == "source" else kN)
            self.schedule[at] = (min(nN, loaded_N), min(nM, loaded_M))


def variant_ifm(source, target, init, side: str, ratio: float, relax: float = 1.0, reratio: int = 0,
                upward: bool = False, **ifm) -> Iterator:
    """Partial-aware IFM (the product's defaults, or ``ifm`` keyword arguments of
    :func:`corrkit.ifm.ifm_refiner`) with the variants; states as the product's (``-1`` marks too)."""
    import inspect

    from corrkit.ifm import ifm_refiner
    from corrkit.partial import common_scale
    from corrkit.wavelet_loop import LoopSettings, SmoothSettings

    d = {k: v.default for k, v in inspect.signature(ifm_refiner).parameters.items()
         if v.default is not inspect.Parameter.empty}
    d.update(ifm)
    solver = PointwiseSolver(d["pointwise"], d["direction"], int(d["sinkhorn_knn"]), float(d["sinkhorn_eps"]),
                             int(d["sinkhorn_iters"]))
    smooth = None
    if int(d["smooth_steps"]) > 0:
        smooth = SmoothSettings(int(d["smooth_steps"]), float(d["smooth_weight"]), float(d["smooth_time"]),
                                int(d["smooth_candidates"] or 0))
    settings = LoopSettings(int(d["n_scales"]), d["filter"], solver, d["samples"], int(d["seed"]), smooth,
                            method="ifm", landmark_weight=float(d["landmark_weight"]))
    partiality = Partiality(side, float(ratio))
    M, N = common_scale(source, target, partiality)
    k_max = min(int(d["k_max"]), source.n_vertices, target.n_vertices)
    k0 = min(int(min(init.C.shape)), k_max)
    schedule = partial_schedule(partiality, k0, int(d["k_step"]), k_max, M.n_vertices, N.n_vertices)
    kM_all = None
    if reratio and side == "target":  # room for a smaller ratio: more functions on the full source
        low = Partiality(side, max(partiality.ratio * RERATIO_FLOOR, 1e-3))
        kM_all = partial_schedule(low, k0, int(d["k_step"]), k_max, M.n_vertices, N.n_vertices)[-1][1]
    loop = VariantLoop(M, N, init, schedule, settings, partiality, kM_all, relax, reratio, upward)
    yield from loop


__all__ = ["RelaxedSolver", "VariantLoop", "unbalanced_sinkhorn", "variant_ifm"]
