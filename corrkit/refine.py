"""Baseline refiners (nearest neighbour, ICP, ZoomOut) as step iterators, and shared machinery.

Every refiner is a generator ``fn(source, target, init, **params)`` yielding
:class:`~corrkit.maps.RefineState` objects: first the state of the initial map (step 0), then one
per iteration; the last one has ``final=True`` and a dense ``p2p``.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from .constraints import LandmarkConstraints, LandmarkTerms, with_landmark_samples
from .maps import InitialMap, RefineState, fmap_to_p2p, nearest_neighbors, p2p_to_fmap, resize_fmap

if TYPE_CHECKING:
    from .shape import Shape

#: Default ``landmark_weight`` of every refiner (declared in the plugin manifests; see :mod:`corrkit.constraints`).
#: Chosen on FAUST_r training pairs (benchmarks/results/landmark_weight_train.jsonl): IFM's mean error
#: was 15.49 / 15.46 / 15.42 / 16.58 at weights 0 / 3 / 10 / 30 (IFM* 17.68 / 17.40 / 18.40 at 0 / 10 / 30).
LANDMARK_WEIGHT = 10.0


class SpectralPair:
    """Eigenbases of a source/target pair, optionally restricted to farthest-point samples.

    The bases are the unit-area ones (:meth:`corrkit.shape.Shape.eigenbasis`, orthonormal for
    ``Shape.mass``), and the samples are taken on the unit-area positions, so nothing here depends
    on the units or the placement of either shape. With ``samples`` set, ``phi_M``/``phi_N`` hold
    only the rows of the sampled vertices and functional maps are fitted by least squares on them;
    :meth:`dense_p2p` always uses all vertices.
    """

    def __init__(self, source, target, k_max: int, samples: int | None = None, seed: int = 0,
                 k_max_N: int | None = None, landmarks: LandmarkConstraints | None = None):
        self.source, self.target = source, target
        self.evals_M, self.full_M = source.eigenbasis(k_max)
        self.evals_N, self.full_N = target.eigenbasis(k_max_N or k_max)
        self.sampled = samples is not None and samples > 0
        self.landmarks = landmarks
        if self.sampled:
            self.idx_M = sample_vertices(source, samples, seed)
            self.idx_N = sample_vertices(target, samples, seed + 1)
            if landmarks is not None:  # the pins must hold on the working map too
                self.idx_M = with_landmark_samples(self.idx_M, landmarks.landmarks[:, 0])[0]
                self.idx_N = with_landmark_samples(self.idx_N, landmarks.landmarks[:, 1])[0]
            self.phi_M, self.phi_N = self.full_M[self.idx_M], self.full_N[self.idx_N]
            self.mass_N = None
        else:
            self.idx_M = self.idx_N = None
            self.phi_M, self.phi_N = self.full_M, self.full_N
            self.mass_N = target.mass
        self.lm_work = None if landmarks is None else landmarks.terms(self.idx_M, self.idx_N)
        self.lm_dense = None if landmarks is None else (landmarks.terms() if self.sampled else self.lm_work)
        self.residuals: np.ndarray | None = None  # of the last pointwise step, before pinning

    def p2p(self, C: np.ndarray, direction: str = "adjoint") -> np.ndarray:
        """Pointwise map between the working vertex sets (samples or all) from ``C``, landmarks pinned."""
        if self.lm_work is None:
            return fmap_to_p2p(C, self.phi_M, self.phi_N, direction)
        p2p, self.residuals = constrained_nn(C, self.phi_M, self.phi_N, direction, self.lm_work)
        return p2p

    def fmap(self, p2p: np.ndarray, k_M: int, k_N: int | None = None) -> np.ndarray:
        """``C = Phi_N^+ Pi Phi_M`` of size ``(k_N, k_M)`` on the working vertex sets."""
        k_N = k_M if k_N is None else k_N
        mass = None if self.mass_N is None else self.mass_N
        return p2p_to_fmap(p2p, self.phi_M[:, :k_M], self.phi_N[:, :k_N], mass)

    def dense_p2p(self, C: np.ndarray, direction: str = "adjoint", info: dict | None = None) -> np.ndarray:
        """Dense pointwise map over every target vertex from ``C`` (chunked, no n x m array), landmarks pinned.

        With landmarks, ``info["landmark_residuals"]`` (if ``info`` is given) is set to the dense
        step's residuals.
        """
        if self.lm_dense is None:
            return fmap_to_p2p(C, self.full_M, self.full_N, direction)
        p2p, residuals = constrained_nn(C, self.full_M, self.full_N, direction, self.lm_dense)
        if info is not None:
            info["landmark_residuals"] = residuals
        return p2p

    def state(self, step: int, k: int, C: np.ndarray, p2p_work: np.ndarray | None, energy: float,
              seconds: float, final: bool = False, direction: str = "adjoint", **info: Any) -> RefineState:
        """A :class:`RefineState` whose dense map is computed lazily when sampled.

        With landmarks, ``info["landmark_residuals"]`` holds each landmark's residual before
        pinning (see :mod:`corrkit.constraints`): of the working map, replaced by the dense
        step's once the dense map of a sampled run is computed.
        """
        if self.residuals is not None:
            info["landmark_residuals"] = self.residuals
        if self.sampled or p2p_work is None:
            return RefineState(step, k, C, energy, seconds, final, info,
                               _dense=lambda: self.dense_p2p(C, direction, info))
        return RefineState(step, k, C, energy, seconds, final, info, _p2p=p2p_work)


def sample_vertices(shape: Shape, count: int, seed: int) -> np.ndarray:
    """``count`` Euclidean farthest-point samples of ``shape`` from seed ``seed``, cached per shape object.

    The same as :func:`corrkit.geometry.farthest_point_sampling`; re-matching a pair after a
    landmark edit reuses them.
    """
    from .geometry import farthest_point_sampling

    cache = _sample_cache.setdefault(shape, {})
    key = (int(count), int(seed))
    if key not in cache:
        cache[key] = farthest_point_sampling(shape.unit_vertices, count, seed)
    return cache[key]


_sample_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def constrained_nn(C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, direction: str,
                   terms: LandmarkTerms) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour pointwise map of ``C`` with the landmark features appended, then pinned.

    Returns ``(p2p, residuals before pinning)``; see :mod:`corrkit.constraints`.
    """
    from .wavelet_loop import embeddings

    X, Y = embeddings(C, phi_M, phi_N, direction)
    return terms.match(X, Y, C.shape[0], nearest_neighbors)


def _embedding_residual(C: np.ndarray, pair: SpectralPair, p2p: np.ndarray) -> float:
    """Mean squared residual ``||Phi_N[j] - (Phi_M C^T)[p2p[j]]||^2`` of the matching."""
    kN, kM = C.shape
    diff = pair.phi_N[:, :kN] - pair.phi_M[p2p, :kM] @ C.T
    return float(np.einsum("ij,ij->", diff, diff) / len(diff))


def _initial_C(init: InitialMap, k: int) -> np.ndarray:
    """The initial map zero-padded or truncated to ``k x k``."""
    return resize_fmap(np.asarray(init.C, float), k, k)


def _start(source, target, init: InitialMap, landmark_weight: float, k_basis: int | None = None,
           samples: int | None = None, seed: int = 0,
           direction: str = "adjoint") -> tuple[SpectralPair, int, np.ndarray, np.ndarray]:
    """A refiner's start: ``(pair, k0, C, p2p)``, the spectral pair of ``k_basis`` eigenfunctions
    (default: the initial map's size ``k0``) steered by ``init``'s landmarks, the initial ``C`` at
    ``k0 x k0`` and its pointwise map."""
    k0 = min(init.C.shape)
    pair = SpectralPair(source, target, k0 if k_basis is None else k_basis, samples, seed,
                        landmarks=LandmarkConstraints.from_init(source, target, init, landmark_weight))
    C = _initial_C(init, k0)
    return pair, k0, C, pair.p2p(C, direction)


def nn_refiner(source: Shape, target: Shape, init: InitialMap, direction: str = "pushforward",
               landmark_weight: float = LANDMARK_WEIGHT) -> Iterator[RefineState]:
    """Nearest-neighbour recovery of the pointwise map from the initial ``C`` (no iterations).

    ``direction`` chooses the paper's Eq. (11) form (``pushforward``) or ZoomOut's (``adjoint``).
    The landmarks of ``init.info["landmarks"]`` are pinned and steer the search with weight
    ``landmark_weight`` (:mod:`corrkit.constraints`), as in every refiner.
    """
    t0 = time.perf_counter()
    pair, k, C, p2p = _start(source, target, init, landmark_weight, direction=direction)
    yield pair.state(0, k, C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0, final=True,
                     total_steps=0)


def icp_refiner(
    source: Shape, target: Shape, init: InitialMap, iterations: int = 10, samples: int | None = None, seed: int = 0,
    tol: float = 1e-10, landmark_weight: float = LANDMARK_WEIGHT,
) -> Iterator[RefineState]:
    """Iterative closest point in the spectral embedding (Ovsjanikov et al. 2012).

    Alternates a nearest-neighbour pointwise map with the closest orthogonal ``C`` (SVD), at the
    initial map's size. Landmarks: see :func:`nn_refiner`.
    """
    t0 = time.perf_counter()
    pair, k, C, p2p = _start(source, target, init, landmark_weight, samples=samples, seed=seed)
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
    source: Shape, target: Shape, init: InitialMap, k_max: int = 100, k_step: int = 1, samples: int | None = None,
    seed: int = 0, landmark_weight: float = LANDMARK_WEIGHT, partial: str = "auto",
    partial_ratio: float | None = None,
) -> Iterator[RefineState]:
    """ZoomOut spectral upsampling (Melzi et al. 2019).

    From the initial ``k0 x k0`` map, for ``k = k0 + k_step, ..., k_max``: pointwise map by
    nearest neighbour between ``Phi_N^k`` and ``Phi_M^k C^T``, then ``C_k = Phi_N^+ Pi Phi_M``
    at size ``k``. With ``samples``, iterations run on Euclidean farthest-point samples and the
    dense map is recovered once at the end. Landmarks: see :func:`nn_refiner`. ``partial``/
    ``partial_ratio``: a partial pair (:mod:`corrkit.partial`) runs
    :func:`corrkit.partial_refine.partial_zoomout`.
    """
    from .partial import partiality_of

    found = partiality_of(source, target, init, partial, partial_ratio)
    if found is not None:
        from .partial_refine import partial_zoomout

        yield from partial_zoomout(source, target, init, found, k_max, k_step, samples, seed, landmark_weight)
        return
    t0 = time.perf_counter()
    pair, k0, C, p2p = _start(source, target, init, landmark_weight, k_max, samples, seed)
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
