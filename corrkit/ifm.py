"""Incremental functional maps with multiscale spectral manifold wavelets (IFM), and MWP.

Paper: Liu et al., "Incremental functional maps based on multiscale spectral manifold wavelets",
The Visual Computer 2022 (Algorithm 1, Eqs. 6, 11 and 13, section 5.3). MWP: Hu et al.,
"Efficient deformable shape correspondence via multiscale spectral manifold wavelets preservation",
CVPR 2021 (the same filtered update at a fixed basis size).

Conventions (corrkit.maps): M = source, N = target; ``p2p[j]`` is the source vertex of target
vertex j (the paper's ``P^T`` is our ``Pi``, n x m); ``C`` is ``(k_N, k_M) = Phi_N^+ Pi Phi_M``.

This module holds the two refiners and their schedules; the loop they share is
:class:`corrkit.wavelet_loop.WaveletLoop`, the Eq. (6) energy
:func:`corrkit.wavelets.wavelet_energy`, and the Dirichlet-aware smooth steps that follow IFM by
default :mod:`corrkit.smooth_steps`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from .maps import InitialMap, RefineState
from .refine import LANDMARK_WEIGHT
from .wavelet_loop import LoopSettings, PointwiseSolver, SmoothSettings, WaveletLoop

if TYPE_CHECKING:
    from .shape import Shape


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
    ``len(evals_M)`` eigenvalues given; compare eigenvalues of the unit-area shapes, as
    :meth:`corrkit.shape.Shape.eigenbasis` gives, so the schedule does not depend on either
    mesh's units) by ``k_step`` (1 in the paper), and ``k_N`` grows uniformly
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


def ifm_refiner(
    source: Shape, target: Shape, init: InitialMap, k_step: int = 5, k_max: int = 100, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "both", pointwise: str = "sinkhorn", sinkhorn_knn: int = 10,
    sinkhorn_eps: float = 0.01, sinkhorn_iters: int = 20, samples: int | None = None, seed: int = 0,
    topological_noise: bool = False, k_limit_M: int | None = None, smooth_steps: int = 2,
    smooth_weight: float = 30.0, smooth_time: float = 2.0, smooth_candidates: int = 32,
    landmark_weight: float = LANDMARK_WEIGHT, partial: str = "auto", partial_ratio: float | None = None,
    partial_keep_start: bool = True, partial_boundary: bool = True,
) -> Iterator[RefineState]:
    """IFM (Algorithm 1 of Liu et al. 2022) as a step iterator of :class:`~corrkit.maps.RefineState`.

    From the initial ``k0 x k0`` map, for ``k = k0, k0 + k_step, ..., k_max``: ``C_k`` by Eq. (13),
    then its pointwise map by the fast Sinkhorn filter (``pointwise="nn"``: nearest neighbour;
    ``direction``: ``"pushforward"`` = Eq. 11, ``"adjoint"`` = ZoomOut's form). ``filter``: where
    the wavelet filter applies (``"both"``: Eq. 13 and Eq. 11, the paper; ``"fmap"``: Eq. 13 only;
    ``"off"``). Step 0 is the initial map (its pointwise map by the same rule); each later state
    carries ``k``, ``C_k``, the pointwise map recovered from ``C_k`` (the next iteration's input;
    on the last step, line 9 of Algorithm 1) and the energy of Eq. (6) of that pair on the working
    vertices. ``samples``: the accelerated variant on Euclidean farthest-point samples (seeded by
    ``seed``), the dense map recovered once at the end. ``topological_noise``: ``k_M`` and ``k_N``
    follow :func:`topological_schedule` (section 5.3), searching ``k_M`` among ``k_limit_M`` source
    eigenvalues (default ``1.5 k_max``).

    ``smooth_steps`` Dirichlet-aware steps at ``k_max`` follow Algorithm 1 (our extension,
    :mod:`corrkit.smooth_steps`; weight ``smooth_weight``, heat time ``smooth_time`` squared edge
    lengths of the finer mesh, each match searched among ``smooth_candidates`` source vertices
    near its smoothed image, 0: among all). The default two were chosen on FAUST_r training pairs
    (0.75x ZoomOut's error against 0.81x without them, and IFM* 0.84x against 0.91x; a third step
    gains 0.5 % and 2 % and costs a quarter more time); ``smooth_steps=0`` is the paper's method.

    The landmarks of ``init.info["landmarks"]`` hold in every state's map (pinned after every
    pointwise step, samples included) and steer every pointwise step with weight
    ``landmark_weight`` (:mod:`corrkit.constraints`); ``info["landmark_residuals"]`` gives each
    landmark's residual before pinning.

    ``partial`` (``auto``, ``off``, ``source``, ``target``; :mod:`corrkit.partial`): a partial pair runs
    :func:`corrkit.partial_refine.partial_ifm` (slanted sizes, part indicator, partial Sinkhorn
    marginals, ``-1`` for target vertices without a counterpart); ``k_max`` then counts the part's
    functions. ``partial_ratio`` replaces the measured area ratio. ``partial_keep_start``: a partial
    target's result is replaced by its start when its geodesic distortion is clearly worse
    (:func:`corrkit.partial_refine.keep_better_start`). ``partial_boundary``: then a partial target's
    vertices near its cut are re-matched by geodesic distances to anchors inside the part
    (:func:`corrkit.partial_band.boundary_rematch`; meshes).
    """
    from .partial import partiality_of

    solver = PointwiseSolver(pointwise, direction, int(sinkhorn_knn), float(sinkhorn_eps), int(sinkhorn_iters))
    n_min = min(source.n_vertices, target.n_vertices)
    k_max = min(int(k_max), n_min)  # a mesh has only n eigenfunctions (small meshes: k_max > n)
    k0 = min(int(min(init.C.shape)), k_max)
    found = partiality_of(source, target, init, partial, partial_ratio)
    smooth = None
    if int(smooth_steps) > 0:
        smooth = SmoothSettings(int(smooth_steps), float(smooth_weight), float(smooth_time),
                                int(smooth_candidates or 0))
    if found is not None:
        from .partial_refine import partial_ifm

        settings = LoopSettings(int(n_scales), filter, solver, samples, int(seed), smooth, method="ifm",
                                landmark_weight=float(landmark_weight))
        yield from partial_ifm(source, target, init, found, int(k_step), k_max, settings, bool(partial_keep_start),
                               bool(partial_boundary))
        return
    kM_all = None
    if topological_noise:
        kM_all = int(k_limit_M or int(np.ceil(1.5 * k_max)))
        ev_M, _ = source.eigenbasis(kM_all)
        ev_N, _ = target.eigenbasis(k_max)
        schedule = topological_schedule(ev_M, ev_N, k0, k_max, int(k_step))
        kM_all = len(ev_M)
    else:
        schedule = ifm_schedule(k0, int(k_step), k_max)
    settings = LoopSettings(int(n_scales), filter, solver, samples, int(seed), smooth, method="ifm",
                            landmark_weight=float(landmark_weight))
    yield from WaveletLoop(source, target, init, schedule, settings, kM_all)


def mwp_refiner(
    source: Shape, target: Shape, init: InitialMap, k: int | None = None, iterations: int = 10, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "fmap", pointwise: str = "nn", sinkhorn_knn: int = 10,
    sinkhorn_eps: float = 0.1, sinkhorn_iters: int = 20, samples: int | None = None, seed: int = 0,
    landmark_weight: float = LANDMARK_WEIGHT,
) -> Iterator[RefineState]:
    """MWP (Hu et al. 2021): the filtered update of Eq. (13) iterated at a fixed size ``k``.

    ``k`` defaults to the initial map's size (a larger ``k`` zero-pads it). Stops after
    ``iterations`` or when the pointwise map no longer changes. The pointwise step is nearest
    neighbour by default (``pointwise="sinkhorn"`` for the fast Sinkhorn filter); the other
    parameters are IFM's (:func:`ifm_refiner`), landmarks included.
    """
    solver = PointwiseSolver(pointwise, direction, int(sinkhorn_knn), float(sinkhorn_eps), int(sinkhorn_iters))
    k = min(int(k or min(init.C.shape)), source.n_vertices, target.n_vertices)
    settings = LoopSettings(int(n_scales), filter, solver, samples, int(seed), stop_when_fixed=True, method="mwp",
                            landmark_weight=float(landmark_weight))
    yield from WaveletLoop(source, target, init, [(k, k)] * int(iterations), settings)
