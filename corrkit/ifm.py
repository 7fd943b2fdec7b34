"""Incremental functional maps with multiscale spectral manifold wavelets (IFM), and MWP.

Paper: Liu et al., "Incremental functional maps based on multiscale spectral manifold wavelets",
The Visual Computer 2022 (Algorithm 1, Eqs. 6, 11 and 13, section 5.3). MWP: Hu et al.,
"Efficient deformable shape correspondence via multiscale spectral manifold wavelets preservation",
CVPR 2021 (the same filtered update at a fixed basis size).

Conventions (corrkit.maps): M = source, N = target; ``p2p[j]`` is the source vertex of target
vertex j (the paper's ``P^T`` is our ``Pi``, n x m); ``C`` is ``(k_N, k_M) = Phi_N^+ Pi Phi_M``.

One iteration at sizes ``(k_N, k_M)`` (Algorithm 1, lines 5-7), with ``W`` the Meyer mask of
:func:`corrkit.wavelets.filter_mask` (``W * C = sum_l g_N,l C g_M,l``):

- pointwise map (line 5, Eq. 11): ``C* = W * C``; every target vertex j gets a source vertex by
  the fast Sinkhorn filter between the rows of ``Phi_N C*`` and ``Phi_M`` (``direction=
  "pushforward"``, the paper's Eq. 11) or between ``Phi_N`` and ``Phi_M C*^T`` (``"adjoint"``,
  ZoomOut's form); ``pointwise="nn"`` uses plain nearest neighbour instead;
- functional map (line 7, Eq. 13): ``C_k = W * (Phi_N^+ Pi Phi_M)`` at the new size.

``filter`` says where ``W`` is applied: ``"both"`` (the paper: Eq. 13 and the ``C*`` of Eq. 11),
``"fmap"`` (Eq. 13 only), ``"pointwise"`` (``C*`` only) or ``"off"`` (ZoomOut's update with the
chosen pointwise solver).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .maps import InitialMap, RefineState, nearest_neighbors
from .wavelets import filter_mask, meyer_frame

DIRECTIONS = ("adjoint", "pushforward")
FILTERS = ("both", "fmap", "pointwise", "off")


@dataclass(frozen=True)
class PointwiseSolver:
    """Settings of the pointwise step: method, direction and fast-Sinkhorn-filter parameters.

    ``epsilon`` is relative to the mean cost on the kNN support (see :func:`corrkit.sinkhorn.sinkhorn`).
    """

    method: str = "sinkhorn"
    direction: str = "adjoint"
    knn: int = 10
    epsilon: float = 0.1
    iterations: int = 20
    tol: float = 0.0
    reverse: str = "uncovered"

    def __post_init__(self):
        if self.method not in ("sinkhorn", "nn"):
            raise ValueError(f"unknown pointwise method {self.method!r}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"unknown direction {self.direction!r}")


def embeddings(C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, direction: str) -> tuple[np.ndarray, np.ndarray]:
    """``(target rows X (n, d), source rows Y (m, d))`` compared by the pointwise step for ``C (k_N, k_M)``.

    ``pushforward`` (Eq. 11): ``X = Phi_N C``, ``Y = Phi_M``; ``adjoint`` (ZoomOut): ``X = Phi_N``,
    ``Y = Phi_M C^T``.
    """
    kN, kM = C.shape
    if direction == "pushforward":
        return phi_N[:, :kN] @ C, np.ascontiguousarray(phi_M[:, :kM])
    if direction == "adjoint":
        return np.ascontiguousarray(phi_N[:, :kN]), phi_M[:, :kM] @ C.T
    raise ValueError(f"unknown direction {direction!r}")


def pointwise_map(
    C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, solver: PointwiseSolver = PointwiseSolver(),
    a: np.ndarray | None = None, b: np.ndarray | None = None,
) -> np.ndarray:
    """Pointwise map ``p2p (n,)`` (target -> source) from ``C (k_N, k_M)`` by ``solver``.

    ``a (n,)``/``b (m,)`` are the Sinkhorn marginals on target/source (None: uniform).
    """
    from .sinkhorn import fast_sinkhorn_filter

    X, Y = embeddings(C, phi_M, phi_N, solver.direction)
    if solver.method == "nn":
        return nearest_neighbors(X, Y)
    return fast_sinkhorn_filter(X, Y, solver.knn, solver.epsilon, solver.iterations, solver.tol, a, b, solver.reverse)


def ifm_schedule(k0: int, k_step: int, k_max: int) -> list[tuple[int, int]]:
    """Sizes ``(k_N, k_M)`` of Algorithm 1: ``k = k0, k0 + k_step, ..., k_max`` (k_max always last)."""
    if k_step < 1:
        raise ValueError("k_step must be >= 1")
    ks = list(range(int(k0), int(k_max) + 1, int(k_step)))
    if not ks:
        ks = [int(k_max)]
    elif ks[-1] != k_max:
        ks.append(int(k_max))
    return [(k, k) for k in ks]


def _count_below(evals: np.ndarray, value: float) -> int:
    """``max{i : lambda_i <= value}`` (1-based count), with a relative tie tolerance of 1e-9."""
    return max(1, int(np.searchsorted(evals, value * (1 + 1e-9) + 1e-300, side="right")))


def topological_schedule(
    evals_M: np.ndarray, evals_N: np.ndarray, k_ini: int, k_max: int, k_step: int = 1
) -> list[tuple[int, int]]:
    """Sizes ``(k_N, k_M)`` of the topological-noise variant (paper section 5.3).

    ``k_N`` runs from ``k_ini`` to ``k_max``; ``k_M`` from ``k_ini^M = max{i : lambda^M_i <=
    lambda^N_k_ini}`` to ``k_max^M = max{i : lambda^M_i <= lambda^N_k_max}`` (searched within the
    ``len(evals_M)`` eigenvalues given) by ``k_step`` (1 in the paper), and ``k_N`` grows uniformly
    (rounded) over the same number of iterations ``n_iter = (k_max^M - k_ini^M) / k_step + 1``. The
    paper writes ``<``; ``<=`` with a 1e-9 relative tolerance makes an exact isometry give
    ``k_M = k_N`` instead of depending on rounding.
    """
    evals_M = np.asarray(evals_M, dtype=np.float64)
    evals_N = np.asarray(evals_N, dtype=np.float64)
    if k_max > len(evals_N):
        raise ValueError(f"k_max={k_max} exceeds the {len(evals_N)} target eigenvalues given")
    kM_ini = _count_below(evals_M, evals_N[k_ini - 1])
    kM_max = max(kM_ini, _count_below(evals_M, evals_N[k_max - 1]))
    kM = list(range(kM_ini, kM_max + 1, int(k_step)))
    if kM[-1] != kM_max:
        kM.append(kM_max)
    kN = np.rint(np.linspace(k_ini, k_max, len(kM))).astype(int) if len(kM) > 1 else np.array([k_max])
    return [(int(a), int(b)) for a, b in zip(kN, kM, strict=True)]


def wavelet_energy(
    C: np.ndarray, p2p: np.ndarray, pinv_M: np.ndarray, pinv_N: np.ndarray,
    frame_M: np.ndarray, frame_N: np.ndarray,
) -> float:
    """Energy of Eq. (6): ``sum_l ||C g_M,l Phi_M^+ - g_N,l Phi_N^+ Pi||_F^2``.

    ``C`` is ``(k_N, k_M)``, ``p2p (n,)`` target -> source, ``pinv_M (k_M, m)`` and ``pinv_N (k_N,
    n)`` the pseudo-inverses (``Phi^T A`` for a full basis), ``frame_*`` the ``(L+1, k)`` kernel
    values. Expanded into ``k x k`` products, so nothing of size ``k x m`` is formed per scale.
    """
    kN, kM = C.shape
    m, n = pinv_M.shape[1], pinv_N.shape[1]
    Pi_T = sp.csr_matrix((np.ones(n), (np.asarray(p2p), np.arange(n))), shape=(m, n))
    Ht = np.asarray(Pi_T @ pinv_N.T)  # (m, k_N): (Phi_N^+ Pi)^T
    FFt = pinv_M @ pinv_M.T
    HFt = Ht.T @ pinv_M.T
    KMM = frame_M.T @ frame_M
    W = frame_N.T @ frame_M
    GN = np.einsum("lk,lk->k", frame_N, frame_N)
    first = float(np.einsum("ab,ab,ab->", C.T @ C, FFt, KMM))
    cross = float(np.einsum("ab,ab,ab->", HFt, C, W))
    last = float(GN @ np.einsum("ia,ia->a", Ht, Ht))
    return first - 2.0 * cross + last


class _WaveletPair:
    """Spectral data of a pair for the wavelet refiners (full or farthest-point-sampled)."""

    def __init__(self, source, target, kM_all: int, kN_all: int, samples: int | None, seed: int,
                 n_scales: int, marginals: str):
        from .refine import SpectralPair

        self.pair = SpectralPair(source, target, kM_all, samples, seed, k_max_N=kN_all)
        self.n_scales = int(n_scales)
        p = self.pair
        self.evals_M, self.evals_N = p.evals_M, p.evals_N
        self.sampled = p.sampled
        if marginals not in ("area", "uniform"):
            raise ValueError(f"unknown marginals {marginals!r}")
        area = marginals == "area"
        self.a_full = target.mass if area else None
        self.b_full = source.mass if area else None
        self.a = None if self.sampled else self.a_full
        self.b = None if self.sampled else self.b_full
        if not self.sampled:
            self._pinv_M = (source.mass[:, None] * p.full_M).T
            self._pinv_N = (target.mass[:, None] * p.full_N).T

    def frame(self, which: str, k: int, lmax: float | None) -> np.ndarray:
        ev = (self.evals_M if which == "M" else self.evals_N)[:k]
        return meyer_frame(ev, self.n_scales, lmax if lmax is not None else float(ev[-1]))

    def pinv(self, which: str, k: int) -> np.ndarray:
        if not self.sampled:
            return (self._pinv_M if which == "M" else self._pinv_N)[:k]
        phi = self.pair.phi_M if which == "M" else self.pair.phi_N
        return np.linalg.pinv(phi[:, :k])


def _resize(C: np.ndarray, kN: int, kM: int) -> np.ndarray:
    out = np.zeros((kN, kM))
    a, b = min(kN, C.shape[0]), min(kM, C.shape[1])
    out[:a, :b] = C[:a, :b]
    return out


def _wavelet_iterations(
    source, target, init: InitialMap, schedule: list[tuple[int, int]], n_scales: int, filter: str,
    lmax: str, solver: PointwiseSolver, samples: int | None, seed: int, marginals: str,
    final_pointwise: str, kM_all: int | None = None, stop_when_fixed: bool = False, method: str = "ifm",
) -> Iterator[RefineState]:
    """Shared loop of IFM and MWP over the sizes in ``schedule``; see the module docstring."""
    if filter not in FILTERS:
        raise ValueError(f"unknown filter placement {filter!r}")
    if lmax not in ("current", "final"):
        raise ValueError(f"unknown lmax mode {lmax!r}")
    if final_pointwise not in ("same", "nn"):
        raise ValueError(f"unknown final_pointwise {final_pointwise!r}")
    t0 = time.perf_counter()
    init_C = np.asarray(init.C, dtype=np.float64)
    kN_all = max(max(s[0] for s in schedule), init_C.shape[0])
    kM_all = max(kM_all or 0, max(s[1] for s in schedule), init_C.shape[1])
    wp = _WaveletPair(source, target, kM_all, kN_all, samples, seed, n_scales, marginals)
    pair = wp.pair
    kN_last, kM_last = schedule[-1]
    fixed_lmax = {"M": float(wp.evals_M[kM_last - 1]), "N": float(wp.evals_N[kN_last - 1])}

    def frames(kN: int, kM: int) -> tuple[np.ndarray, np.ndarray]:
        lN = fixed_lmax["N"] if lmax == "final" else None
        lM = fixed_lmax["M"] if lmax == "final" else None
        return wp.frame("N", kN, lN), wp.frame("M", kM, lM)

    def pointwise(C: np.ndarray, dense: bool = False) -> np.ndarray:
        if filter in ("both", "pointwise"):
            fN, fM = frames(*C.shape)
            C = filter_mask(fN, fM) * C
        if dense:
            s = solver if final_pointwise == "same" else PointwiseSolver("nn", solver.direction)
            return pointwise_map(C, pair.full_M, pair.full_N, s, wp.a_full, wp.b_full)
        return pointwise_map(C, pair.phi_M, pair.phi_N, solver, wp.a, wp.b)

    def energy(C: np.ndarray, p2p: np.ndarray) -> float:
        kN, kM = C.shape
        fN, fM = frames(kN, kM)
        return wavelet_energy(C, p2p, wp.pinv("M", kM), wp.pinv("N", kN), fM, fN)

    def make_state(step: int, C: np.ndarray, p2p: np.ndarray, seconds: float, final: bool, **info) -> RefineState:
        info.update(k_N=C.shape[0], k_M=C.shape[1], method=method)
        k = int(max(C.shape))
        e = energy(C, p2p)
        if not wp.sampled:
            return RefineState(step, k, C, e, seconds, final, info, _p2p=p2p)
        state = RefineState(step, k, C, e, seconds, final, info, _dense=lambda: pointwise(C, dense=True))
        info["p2p_samples"] = p2p
        return state

    kN0, kM0 = schedule[0]
    C = _resize(init_C, kN0, kM0)
    p2p = pointwise(C)
    yield make_state(0, C, p2p, time.perf_counter() - t0, False)
    for step, (kN, kM) in enumerate(schedule, start=1):
        t0 = time.perf_counter()
        C = pair.fmap(p2p, kM, kN)
        if filter in ("both", "fmap"):
            fN, fM = frames(kN, kM)
            C = filter_mask(fN, fM) * C
        new = pointwise(C)
        final = step == len(schedule) or (stop_when_fixed and np.array_equal(new, p2p))
        changed = int(np.count_nonzero(new != p2p))
        p2p = new
        state = make_state(step, C, p2p, 0.0, final, changed=changed)
        if final and wp.sampled:
            state.p2p  # noqa: B018 - dense recovery (Algorithm 1, line 9) timed in the last step
        state.seconds = time.perf_counter() - t0
        yield state
        if final:
            return


def _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol, sinkhorn_reverse):
    return PointwiseSolver(pointwise, direction, int(sinkhorn_knn), float(sinkhorn_eps), int(sinkhorn_iters),
                           float(sinkhorn_tol), sinkhorn_reverse)


def ifm_refiner(
    source, target, init: InitialMap, k_step: int = 5, k_max: int = 100, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "both", lmax: str = "current", pointwise: str = "sinkhorn",
    sinkhorn_knn: int = 10, sinkhorn_eps: float = 0.1, sinkhorn_iters: int = 20, sinkhorn_tol: float = 0.0,
    sinkhorn_reverse: str = "uncovered", marginals: str = "area", samples: int | None = None, seed: int = 0,
    final_pointwise: str = "same", topological_noise: bool = False, k_limit_M: int | None = None,
) -> Iterator[RefineState]:
    """IFM (Algorithm 1 of Liu et al. 2022) as a step iterator of :class:`~corrkit.maps.RefineState`.

    From the initial ``k0 x k0`` map, for ``k = k0, k0 + k_step, ..., k_max``: pointwise map by the
    fast Sinkhorn filter (``direction``: ``"pushforward"`` = Eq. 11, ``"adjoint"`` = ZoomOut's
    form), then ``C_k`` by Eq. (13). Step 0 is the initial map (its pointwise map by the same
    rule); each later state carries ``k``, ``C_k``, the pointwise map recovered from ``C_k`` (the
    next iteration's input; on the last step, line 9 of Algorithm 1) and the energy of Eq. (6) of
    that pair on the working vertices. ``samples``: the accelerated variant on Euclidean
    farthest-point samples (seeded by ``seed``), the dense map recovered once at the end
    (``final_pointwise="same"`` by the same solver on all vertices, ``"nn"`` by nearest
    neighbour). ``topological_noise``: ``k_M`` and ``k_N`` follow
    :func:`topological_schedule` (section 5.3), searching ``k_M`` among ``k_limit_M`` source
    eigenvalues (default ``1.5 k_max``). ``marginals``: Sinkhorn marginals from vertex areas or
    uniform (always uniform on samples).
    """
    solver = _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol,
                     sinkhorn_reverse)
    k0 = int(min(init.C.shape))
    k_max = int(k_max)
    kM_all = None
    if topological_noise:
        kM_all = int(k_limit_M or int(np.ceil(1.5 * k_max)))
        ev_M, _ = source.eigenbasis(kM_all)
        ev_N, _ = target.eigenbasis(k_max)
        schedule = topological_schedule(ev_M, ev_N, k0, k_max, int(k_step))
        kM_all = len(ev_M)
    else:
        schedule = ifm_schedule(k0, int(k_step), k_max)
    yield from _wavelet_iterations(
        source, target, init, schedule, n_scales, filter, lmax, solver, samples, seed, marginals,
        final_pointwise, kM_all=kM_all, method="ifm",
    )


def mwp_refiner(
    source, target, init: InitialMap, k: int | None = None, iterations: int = 10, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "fmap", pointwise: str = "nn", sinkhorn_knn: int = 10,
    sinkhorn_eps: float = 0.1, sinkhorn_iters: int = 20, sinkhorn_tol: float = 0.0,
    sinkhorn_reverse: str = "uncovered", marginals: str = "area", samples: int | None = None, seed: int = 0,
) -> Iterator[RefineState]:
    """MWP (Hu et al. 2021): the filtered update of Eq. (13) iterated at a fixed size ``k``.

    ``k`` defaults to the initial map's size (a larger ``k`` zero-pads it). Stops after
    ``iterations`` or when the pointwise map no longer changes. The pointwise step is nearest
    neighbour by default (``pointwise="sinkhorn"`` for the fast Sinkhorn filter).
    """
    solver = _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol,
                     sinkhorn_reverse)
    k = int(k or min(init.C.shape))
    schedule = [(k, k)] * int(iterations)
    yield from _wavelet_iterations(
        source, target, init, schedule, n_scales, filter, "current", solver, samples, seed, marginals,
        "same", stop_when_fixed=True, method="mwp",
    )
