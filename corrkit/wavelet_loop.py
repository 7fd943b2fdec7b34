"""The loop IFM and MWP share: wavelet-filtered functional maps over a schedule of basis sizes.

Conventions (corrkit.maps): M = source, N = target; ``p2p[j]`` is the source vertex of target
vertex j; ``C`` is ``(k_N, k_M) = Phi_N^+ Pi Phi_M``. ``W`` is the Meyer mask of
:func:`corrkit.wavelets.filter_mask` (``W * C = sum_l g_N,l C g_M,l``), each frame adapted to the
largest eigenvalue in use.

:class:`WaveletLoop` runs, from the initial map resized to the first size of the schedule:

- step 0: the pointwise map of the initial ``C``;
- one step per size ``(k_N, k_M)`` (Algorithm 1, lines 5-7 of Liu et al. 2022): ``C = W * (Phi_N^+
  Pi Phi_M)`` (Eq. 13), then the pointwise map of ``C* = W * C`` (Eq. 11) by the
  :class:`PointwiseSolver`;
- optionally, Dirichlet-aware smooth steps at the final size on all vertices
  (:mod:`corrkit.smooth_steps`).

``filter`` says where ``W`` is applied: ``"both"`` (the paper: Eq. 13 and the ``C*`` of Eq. 11),
``"fmap"`` (Eq. 13 only; MWP's form) or ``"off"`` (ZoomOut's update with the chosen solver). With
``samples``, the steps run on farthest-point samples and the dense map is recovered once at the
end: by nearest neighbour when smooth steps follow (they re-solve it with the main solver), else
by the main solver on all vertices.
"""

from __future__ import annotations

import functools
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .maps import InitialMap, RefineState, nearest_neighbors, resize_fmap
from .wavelets import filter_mask, meyer_frame

if TYPE_CHECKING:
    from .sinkhorn import Candidates

DIRECTIONS = ("adjoint", "pushforward")
FILTERS = ("both", "fmap", "off")


def embeddings(C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, direction: str) -> tuple[np.ndarray, np.ndarray]:
    """``(target rows X (n, d), source rows Y (m, d))`` compared by the pointwise step for ``C (k_N, k_M)``.

    ``pushforward`` (Eq. 11): ``X = Phi_N C``, ``Y = Phi_M``; ``adjoint`` (ZoomOut): ``X = Phi_N``,
    ``Y = Phi_M C^T``.
    """
    from .threads import matmul

    kN, kM = C.shape
    if direction == "pushforward":
        return matmul(phi_N[:, :kN], C), np.ascontiguousarray(phi_M[:, :kM])
    if direction == "adjoint":
        return np.ascontiguousarray(phi_N[:, :kN]), matmul(phi_M[:, :kM], C.T)
    raise ValueError(f"unknown direction {direction!r}")


@dataclass(frozen=True)
class PointwiseSolver:
    """The pointwise step: ``method`` (``sinkhorn`` or ``nn``), ``direction`` and the fast Sinkhorn filter's settings.

    ``epsilon`` is relative to the mean cost on the kNN support (see :func:`corrkit.sinkhorn.sinkhorn`);
    the Sinkhorn iterations run ``iterations`` times (no tolerance), and source vertices no target
    vertex reached get their own nearest targets in the support (``reverse="uncovered"``).
    """

    method: str = "sinkhorn"
    direction: str = "adjoint"
    knn: int = 10
    epsilon: float = 0.01
    iterations: int = 20

    def __post_init__(self):
        if self.method not in ("sinkhorn", "nn"):
            raise ValueError(f"unknown pointwise method {self.method!r}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"unknown direction {self.direction!r}")

    def match(self, X: np.ndarray, Y: np.ndarray, a: np.ndarray | None = None, b: np.ndarray | None = None,
              candidates: Candidates | None = None) -> np.ndarray:
        """Target rows ``X (n, d)`` to source rows ``Y (m, d)``: ``p2p (n,)``.

        ``a (n,)``/``b (m,)``: Sinkhorn marginals (None: uniform); ``candidates``: optional
        ``(fwd, rev)`` restricting the search (see :func:`corrkit.sinkhorn.knn_support`).
        """
        from .sinkhorn import fast_sinkhorn_filter, knn_among

        if self.method == "nn":
            if candidates is not None:
                return knn_among(X, Y, candidates[0], 1)[0][:, 0]
            return nearest_neighbors(X, Y)
        return fast_sinkhorn_filter(X, Y, self.knn, self.epsilon, self.iterations, 0.0, a, b, "uncovered",
                                    candidates=candidates)


@dataclass(frozen=True)
class SmoothSettings:
    """The Dirichlet-aware steps after Algorithm 1 (see :mod:`corrkit.smooth_steps`)."""

    steps: int = 2
    weight: float = 30.0
    heat_time: float = 2.0  # in squared mean edge lengths of the finer mesh
    candidates: int = 32  # 0: search every source vertex


@dataclass(frozen=True)
class LoopSettings:
    """Everything that configures one run of :class:`WaveletLoop`."""

    n_scales: int = 7
    filter: str = "both"
    solver: PointwiseSolver = field(default_factory=PointwiseSolver)
    samples: int | None = None
    seed: int = 0
    smooth: SmoothSettings | None = None
    stop_when_fixed: bool = False  # MWP: stop once the pointwise map no longer changes
    method: str = "ifm"  # reported in every state's info
    landmark_weight: float = 0.0  # steering weight of the landmarks (corrkit.constraints); they are always pinned

    def __post_init__(self):
        if self.filter not in FILTERS:
            raise ValueError(f"unknown filter placement {self.filter!r}")


_FRAMES: OrderedDict = OrderedDict()
#: Frames kept by :func:`cached_frame` (most recently used): a schedule needs ~30 per pair.
FRAME_CACHE_ENTRIES = 512


def cached_frame(evals: np.ndarray, n_scales: int) -> np.ndarray:
    """``meyer_frame(evals, n_scales, evals[-1])``, read-only, cached by the exact eigenvalues.

    A re-match after a landmark edit builds new :class:`WaveletBases` on the same spectra and asked
    for the same ~30 frames again (9 ms of a 5k edit). The key is the eigenvalues' bytes, so a
    frame is reused only for bit-identical input and cannot go stale.
    """
    ev = np.ascontiguousarray(evals, dtype=np.float64)
    key = (ev.tobytes(), int(n_scales))
    frame = _FRAMES.get(key)
    if frame is None:
        frame = meyer_frame(ev, n_scales, float(ev[-1]))
        frame.flags.writeable = False  # shared between runs
        _FRAMES[key] = frame
        while len(_FRAMES) > FRAME_CACHE_ENTRIES:
            _FRAMES.popitem(last=False)
    else:
        _FRAMES.move_to_end(key)
    return frame


class WaveletBases:
    """Spectral data of a pair for the wavelet loop: bases (full or sampled), pseudo-inverses, frames."""

    def __init__(self, source, target, kM_all: int, kN_all: int, samples: int | None, seed: int, n_scales: int,
                 landmarks=None):
        from .refine import SpectralPair

        self.pair = p = SpectralPair(source, target, kM_all, samples, seed, k_max_N=kN_all, landmarks=landmarks)
        self.n_scales = int(n_scales)
        self.evals_M, self.evals_N = p.evals_M, p.evals_N
        self.sampled = p.sampled
        self._frames: dict[tuple, np.ndarray] = {}
        self._pinvs: dict[tuple, np.ndarray] = {}
        if not self.sampled:
            self._pinv_M = (source.mass[:, None] * p.full_M).T
            self._pinv_N = (target.mass[:, None] * p.full_N).T
        else:
            # Nested QR: the first k columns of Phi_s are Q[:, :k] R[:k, :k], so every truncation's
            # pseudo-inverse is a triangular solve (no SVD or lstsq per step).
            self._qr = {"M": np.linalg.qr(p.phi_M), "N": np.linalg.qr(p.phi_N)}

    def bases(self, dense: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi_M, Phi_N)`` on all vertices (``dense``) or on the working vertices."""
        p = self.pair
        return (p.full_M, p.full_N) if dense or not self.sampled else (p.phi_M, p.phi_N)

    def marginals(self, dense: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Sinkhorn marginals ``(target, source)``: vertex areas on all vertices, uniform on samples."""
        if dense or not self.sampled:
            return self.pair.target.mass, self.pair.source.mass
        return None, None

    def frame(self, which: str, k: int) -> np.ndarray:
        """Meyer kernel values ``(n_scales, k)`` of the first ``k`` eigenvalues of ``which`` ("M" or "N")."""
        key = (which, k)
        if key not in self._frames:
            ev = (self.evals_M if which == "M" else self.evals_N)[:k]
            self._frames[key] = cached_frame(ev, self.n_scales)
        return self._frames[key]

    def mask(self, kN: int, kM: int) -> np.ndarray:
        """The ``(k_N, k_M)`` filter mask ``W`` of Eq. (13)."""
        return filter_mask(self.frame("N", kN), self.frame("M", kM))

    def pinv(self, which: str, k: int) -> np.ndarray:
        """``Phi^+`` (``k x working vertices``) of the working basis."""
        if not self.sampled:
            return (self._pinv_M if which == "M" else self._pinv_N)[:k]
        key = (which, k)
        if key not in self._pinvs:
            from scipy.linalg import solve_triangular

            Q, R = self._qr[which]
            self._pinvs[key] = np.asfortranarray(solve_triangular(R[:k, :k], Q[:, :k].T))
        return self._pinvs[key]

    def pinv_full(self, which: str, k: int) -> np.ndarray:
        """``Phi^T A`` of the full basis (all vertices)."""
        if not self.sampled:
            return self.pinv(which, k)
        key = ("full", which, k)
        if key not in self._pinvs:
            p = self.pair
            shape, phi = (p.source, p.full_M) if which == "M" else (p.target, p.full_N)
            self._pinvs[key] = (shape.mass[:, None] * phi[:, :k]).T
        return self._pinvs[key]

    def gram(self, which: str, k: int, full: bool = False) -> np.ndarray:
        """``Phi^+ Phi^+^T`` (``k x k``) of the working (or, with ``full``, the full) basis, cached."""
        key = ("gram", which, k, full or not self.sampled)
        if key not in self._pinvs:
            from .threads import matmul

            F = self.pinv_full(which, k) if full else self.pinv(which, k)
            self._pinvs[key] = matmul(F, F.T)
        return self._pinvs[key]

    def fmap(self, p2p: np.ndarray, kM: int, kN: int) -> np.ndarray:
        """``C = Phi_N^+ Pi Phi_M`` (``k_N x k_M``) on the working vertices."""
        return self.pinv("N", kN) @ self.pair.phi_M[p2p, :kM]

    def energy(self, C: np.ndarray, p2p: np.ndarray, full: bool = False) -> float:
        """Eq. (6) of the pair ``(C, p2p)`` on the working (or, with ``full``, all) vertices."""
        from .wavelets import wavelet_energy

        kN, kM = C.shape
        fN, fM = self.frame("N", kN), self.frame("M", kM)
        if full:
            return wavelet_energy(C, p2p, self.pinv_full("M", kM), self.pinv_full("N", kN), fM, fN,
                                  self.gram("M", kM, True))
        return wavelet_energy(C, p2p, self.pinv("M", kM), self.pinv("N", kN), fM, fN, self.gram("M", kM))


class WaveletLoop:
    """IFM's and MWP's step iterator over ``schedule``: ``for state in WaveletLoop(...)``.

    ``schedule`` lists the sizes ``(k_N, k_M)`` of the steps; ``kM_all`` how many source
    eigenpairs to load (at least the largest ``k_M``). Yields a :class:`~corrkit.maps.RefineState`
    after step 0, each step of the schedule and each smooth step; see the module docstring.
    """

    bases_type = WaveletBases  # partial matching substitutes bases with part-aware marginals

    def __init__(self, source, target, init: InitialMap, schedule: list[tuple[int, int]], settings: LoopSettings,
                 kM_all: int | None = None):
        self.source, self.target, self.init = source, target, init
        self.schedule = schedule
        self.settings = settings
        self.kM_all = kM_all
        smooth = settings.smooth
        self.smooth_steps = smooth.steps if smooth is not None else 0
        self.total_steps = len(schedule) + self.smooth_steps  # the number of the last step planned
        # A sampled run recovers its dense map by nearest neighbour when smooth steps follow (they
        # re-solve it with the main solver, so a cheap start is enough), else by the main solver.
        self.dense_solver = (PointwiseSolver("nn", settings.solver.direction) if self.smooth_steps
                             else settings.solver)
        self.bases: WaveletBases | None = None  # loaded when the iteration starts (the sampling is timed)
        self.residuals: np.ndarray | None = None  # landmark residuals of the last pointwise step, before pinning

    # -- the two operations of a step ------------------------------------------------------------

    def filtered_fmap(self, C: np.ndarray) -> np.ndarray:
        """``W * C`` where the filter applies to Eq. (13), else ``C``."""
        return self.bases.mask(*C.shape) * C if self.settings.filter in ("both", "fmap") else C

    def pointwise(self, C: np.ndarray, dense: bool = False, extra: tuple[np.ndarray, np.ndarray] | None = None,
                  candidates: Candidates | None = None, solver: PointwiseSolver | None = None) -> np.ndarray:
        """The pointwise map of ``C`` (working vertices, or all with ``dense``), Eq. (11).

        ``extra``: columns appended to the target and source rows (the smooth steps' terms);
        ``solver`` overrides the solver (default: the main one, or on all vertices of a sampled
        run the dense-recovery one).
        """
        b = self.bases
        phi_M, phi_N = b.bases(dense)
        Cf = b.mask(*C.shape) * C if self.settings.filter == "both" else C
        X, Y = embeddings(Cf, phi_M, phi_N, self.settings.solver.direction)
        spectral = X.shape[1]
        if extra is not None:
            X, Y = np.hstack([X, extra[0]]), np.hstack([Y, extra[1]])
        chosen = solver or (self.dense_solver if dense else self.settings.solver)
        terms = b.pair.lm_dense if dense else b.pair.lm_work
        if terms is None:
            p2p = chosen.match(X, Y, *b.marginals(dense), candidates)
        else:
            p2p, self.residuals = terms.match(X, Y, Cf.shape[0],
                                              lambda X, Y: chosen.match(X, Y, *b.marginals(dense), candidates),
                                              spectral)
        self.matched(X[:, :spectral], Y[:, :spectral], p2p, dense)
        return p2p

    def matched(self, X: np.ndarray, Y: np.ndarray, p2p: np.ndarray, dense: bool) -> None:
        """Called after every pointwise step with its spectral rows and result (a hook for partial matching)."""

    def _dense_map(self, C: np.ndarray, info: dict) -> np.ndarray:
        """The dense map of a sampled state (its landmark residuals replace the working map's in ``info``)."""
        p2p = self.pointwise(C, dense=True)
        if self.residuals is not None:
            info["landmark_residuals"] = self.residuals
        return p2p

    def state(self, step: int, C: np.ndarray, p2p: np.ndarray, seconds: float, final: bool, **info: Any) -> RefineState:
        """The state after a step of Algorithm 1 (working map ``p2p``; dense map lazily when sampled)."""
        info.update(k_N=C.shape[0], k_M=C.shape[1], method=self.settings.method, total_steps=self.total_steps)
        if self.residuals is not None:
            info["landmark_residuals"] = self.residuals
        k = int(max(C.shape))
        # Eq. (6) when first read (a re-match after an edit never reads it; the live plot does)
        energy = functools.partial(self.bases.energy, C, p2p)
        if not self.bases.sampled:
            return RefineState(step, k, C, seconds=seconds, final=final, info=info, _p2p=p2p, _energy=energy)
        state = RefineState(step, k, C, seconds=seconds, final=final, info=info,
                            _dense=lambda: self._dense_map(C, info), _energy=energy)
        info["p2p_samples"] = p2p
        return state

    # -- the loop ---------------------------------------------------------------------------------

    def __iter__(self) -> Iterator[RefineState]:
        t0 = time.perf_counter()
        s = self.settings
        init_C = np.asarray(self.init.C, dtype=np.float64)
        kN_all = max(max(k[0] for k in self.schedule), init_C.shape[0])
        kM_all = max(self.kM_all or 0, max(k[1] for k in self.schedule), init_C.shape[1])
        from .constraints import LandmarkConstraints

        landmarks = LandmarkConstraints.from_init(self.source, self.target, self.init, s.landmark_weight)
        self.bases = self.bases_type(self.source, self.target, kM_all, kN_all, s.samples, s.seed, s.n_scales,
                                     landmarks)
        if self.smooth_steps:
            from .smooth_steps import cached_terms
            from .threads import in_background

            # The smooth steps' setup (a sparse LU, a kd-tree query; cached per pair of shapes) on the
            # other core while Algorithm 1 runs here (after the sampling, whose Python loop would
            # contend for the GIL).
            setup = in_background(cached_terms, self.source, self.target, s.smooth.weight, s.smooth.heat_time,
                                  int(s.smooth.candidates))
        C = resize_fmap(init_C, *self.schedule[0])
        p2p = self.pointwise(C)
        yield self.state(0, C, p2p, time.perf_counter() - t0, False)
        for step, (kN, kM) in enumerate(self.schedule, start=1):
            t0 = time.perf_counter()
            C = self.filtered_fmap(self.bases.fmap(p2p, kM, kN))
            new = self.pointwise(C)
            final = step == len(self.schedule) or (s.stop_when_fixed and np.array_equal(new, p2p))
            changed = int(np.count_nonzero(new != p2p))
            p2p = new
            last = final and not self.smooth_steps
            state = self.state(step, C, p2p, 0.0, last, changed=changed)
            if last and self.bases.sampled:
                state.p2p  # noqa: B018 - dense recovery (Algorithm 1, line 9) timed in the last step
            state.seconds = time.perf_counter() - t0
            yield state
            if final:
                break
        if self.smooth_steps:
            yield from self._smooth_steps(step, C, state, setup)

    def _smooth_steps(self, step: int, C: np.ndarray, state: RefineState, setup) -> Iterator[RefineState]:
        """Dirichlet-aware steps at the final size, on all vertices, after Algorithm 1's last ``state``.

        ``setup`` is the future of the run's :class:`~corrkit.smooth_steps.SmoothTerms`.
        """
        from .maps import p2p_to_fmap

        t0 = time.perf_counter()
        dense = state.p2p
        full_M, full_N = self.bases.bases(True)
        kN, kM = C.shape
        terms = setup.result()
        for extra_step in range(1, self.smooth_steps + 1):
            extra, candidates = terms.terms(dense, kN)
            # The main solver (Sinkhorn by default) even after a nearest-neighbour dense recovery:
            # the smoothing gains rely on the plan's balance (measured: with nearest neighbour it loses).
            dense = self.pointwise(C, dense=True, extra=extra, candidates=candidates, solver=self.settings.solver)
            C = self.filtered_fmap(p2p_to_fmap(dense, full_M[:, :kM], full_N[:, :kN], self.target.mass))
            energy = functools.partial(self.bases.energy, C, dense, full=True)  # when first read
            final = extra_step == self.smooth_steps
            info = {"k_N": kN, "k_M": kM, "method": self.settings.method, "smooth_step": extra_step,
                    "total_steps": self.total_steps}
            if self.residuals is not None:
                info["landmark_residuals"] = self.residuals
            yield RefineState(step + extra_step, int(max(C.shape)), C, seconds=time.perf_counter() - t0, final=final,
                              info=info, _p2p=dense, _energy=energy)
            t0 = time.perf_counter()
