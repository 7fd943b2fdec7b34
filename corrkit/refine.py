"""Baseline refiners (nearest neighbour, ICP, ZoomOut) as step iterators, and shared machinery.

Every refiner is a generator ``fn(source, target, init, **params)`` yielding
:class:`~corrkit.maps.RefineState` objects: first the state of the initial map (step 0), then one
per iteration; the last one has ``final=True`` and a dense ``p2p``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from .maps import InitialMap, RefineState, fmap_to_p2p, p2p_to_fmap, resize_fmap


class SpectralPair:
    """Eigenbases of a source/target pair, optionally restricted to farthest-point samples.

    With ``samples`` set, ``phi_M``/``phi_N`` hold only the rows of the sampled vertices and
    functional maps are fitted by least squares on them; :meth:`dense_p2p` always uses all
    vertices.
    """

    def __init__(self, source, target, k_max: int, samples: int | None = None, seed: int = 0,
                 k_max_N: int | None = None):
        from .geometry import farthest_point_sampling

        self.source, self.target = source, target
        self.evals_M, self.full_M = source.eigenbasis(k_max)
        self.evals_N, self.full_N = target.eigenbasis(k_max_N or k_max)
        self.sampled = samples is not None and samples > 0
        if self.sampled:
            self.idx_M = farthest_point_sampling(source.vertices, samples, seed)
            self.idx_N = farthest_point_sampling(target.vertices, samples, seed + 1)
            self.phi_M, self.phi_N = self.full_M[self.idx_M], self.full_N[self.idx_N]
            self.mass_N = None
        else:
            self.idx_M = self.idx_N = None
            self.phi_M, self.phi_N = self.full_M, self.full_N
            self.mass_N = target.mass

    def p2p(self, C: np.ndarray, direction: str = "adjoint") -> np.ndarray:
        """Pointwise map between the working vertex sets (samples or all) from ``C``."""
        return fmap_to_p2p(C, self.phi_M, self.phi_N, direction)

    def fmap(self, p2p: np.ndarray, k_M: int, k_N: int | None = None) -> np.ndarray:
        """``C = Phi_N^+ Pi Phi_M`` of size ``(k_N, k_M)`` on the working vertex sets."""
        k_N = k_M if k_N is None else k_N
        mass = None if self.mass_N is None else self.mass_N
        return p2p_to_fmap(p2p, self.phi_M[:, :k_M], self.phi_N[:, :k_N], mass)

    def dense_p2p(self, C: np.ndarray, direction: str = "adjoint") -> np.ndarray:
        """Dense pointwise map over every target vertex from ``C`` (chunked, no n x m array)."""
        return fmap_to_p2p(C, self.full_M, self.full_N, direction)

    def state(self, step: int, k: int, C: np.ndarray, p2p_work: np.ndarray | None, energy: float,
              seconds: float, final: bool = False, direction: str = "adjoint", **info) -> RefineState:
        """A :class:`RefineState` whose dense map is computed lazily when sampled."""
        if self.sampled or p2p_work is None:
            return RefineState(step, k, C, energy, seconds, final, info, _dense=lambda: self.dense_p2p(C, direction))
        return RefineState(step, k, C, energy, seconds, final, info, _p2p=p2p_work)


def _embedding_residual(C: np.ndarray, pair: SpectralPair, p2p: np.ndarray) -> float:
    """Mean squared residual ``||Phi_N[j] - (Phi_M C^T)[p2p[j]]||^2`` of the matching."""
    kN, kM = C.shape
    diff = pair.phi_N[:, :kN] - pair.phi_M[p2p, :kM] @ C.T
    return float(np.einsum("ij,ij->", diff, diff) / len(diff))


def _initial_C(init: InitialMap, k: int) -> np.ndarray:
    """The initial map zero-padded or truncated to ``k x k``."""
    return resize_fmap(np.asarray(init.C, float), k, k)


def nn_refiner(source, target, init: InitialMap, direction: str = "pushforward") -> Iterator[RefineState]:
    """Nearest-neighbour recovery of the pointwise map from the initial ``C`` (no iterations).

    ``direction`` chooses the paper's Eq. (11) form (``pushforward``) or ZoomOut's (``adjoint``).
    """
    t0 = time.perf_counter()
    k = min(init.C.shape)
    pair = SpectralPair(source, target, k)
    C = _initial_C(init, k)
    p2p = pair.p2p(C, direction)
    yield pair.state(0, k, C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0, final=True,
                     total_steps=0)


def icp_refiner(
    source, target, init: InitialMap, iterations: int = 10, samples: int | None = None, seed: int = 0,
    tol: float = 1e-10,
) -> Iterator[RefineState]:
    """Iterative closest point in the spectral embedding (Ovsjanikov et al. 2012).

    Alternates a nearest-neighbour pointwise map with the closest orthogonal ``C`` (SVD), at the
    initial map's size.
    """
    t0 = time.perf_counter()
    k = min(init.C.shape)
    pair = SpectralPair(source, target, k, samples, seed)
    C = _initial_C(init, k)
    p2p = pair.p2p(C)
    yield pair.state(0, k, C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0,
                     total_steps=iterations)
    previous = np.inf
    for it in range(1, iterations + 1):
        t0 = time.perf_counter()
        U, _, Vt = np.linalg.svd(pair.fmap(p2p, k))
        C = U @ Vt
        p2p = pair.p2p(C)
        energy = _embedding_residual(C, pair, p2p)
        done = it == iterations or abs(previous - energy) <= tol * max(energy, 1e-300)
        yield pair.state(it, k, C, p2p, energy, time.perf_counter() - t0, final=done, total_steps=iterations)
        if done:
            return
        previous = energy


def zoomout_refiner(
    source, target, init: InitialMap, k_max: int = 100, k_step: int = 1, samples: int | None = None,
    seed: int = 0, partial: str = "auto", partial_ratio: float | None = None,
) -> Iterator[RefineState]:
    """ZoomOut spectral upsampling (Melzi et al. 2019).

    From the initial ``k0 x k0`` map, for ``k = k0 + k_step, ..., k_max``: pointwise map by
    nearest neighbour between ``Phi_N^k`` and ``Phi_M^k C^T``, then ``C_k = Phi_N^+ Pi Phi_M``
    at size ``k``. With ``samples``, iterations run on Euclidean farthest-point samples and the
    dense map is recovered once at the end. ``partial``/``partial_ratio``: a partial pair
    (:mod:`corrkit.partial`) runs :func:`corrkit.partial_refine.partial_zoomout`.
    """
    from .partial import partiality_of

    found = partiality_of(source, target, init, partial, partial_ratio)
    if found is not None:
        from .partial_refine import partial_zoomout

        yield from partial_zoomout(source, target, init, found, k_max, k_step, samples, seed)
        return
    t0 = time.perf_counter()
    k0 = min(init.C.shape)
    pair = SpectralPair(source, target, k_max, samples, seed)
    C = _initial_C(init, k0)
    p2p = pair.p2p(C)
    ks = list(range(k0 + k_step, k_max + 1, k_step))
    if ks and ks[-1] != k_max:
        ks.append(k_max)
    total = max(len(ks), 1)
    yield pair.state(0, k0, C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0, total_steps=total)
    for step, k in enumerate(ks, start=1):
        t0 = time.perf_counter()
        C = pair.fmap(p2p, k)
        p2p = pair.p2p(C)
        final = step == len(ks)
        if final and pair.sampled:
            state = pair.state(step, k, C, None, float("nan"), 0.0, final=True, total_steps=total)
            state.p2p  # noqa: B018 - dense recovery, timed as part of the last step
            state.energy = _embedding_residual(C, pair, p2p)
            state.seconds = time.perf_counter() - t0
            yield state
        else:
            yield pair.state(step, k, C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0,
                             final=final, total_steps=total)
    if not ks:
        st = pair.state(1, k0, C, p2p, _embedding_residual(C, pair, p2p), 0.0, final=True, total_steps=total)
        st.p2p  # noqa: B018 - dense recovery
        yield st
