"""Pointwise and functional maps: conventions, conversions and the refiner state.

Conventions (used everywhere in corrkit):

- ``M`` is the source shape (m vertices), ``N`` the target (n vertices).
- A pointwise map is an int array ``p2p`` of length n: ``p2p[j]`` is the source vertex matched to
  target vertex ``j`` (the map T: N -> M). As a matrix, Pi (n x m) with ``Pi[j, p2p[j]] = 1``; it
  pulls a function f on M back to N as ``Pi @ f`` (``f[p2p]``).
- A functional map ``C`` has shape ``(k_N, k_M)`` and carries spectral coefficients of functions on
  M to coefficients on N: ``C = Phi_N^+ Pi Phi_M`` with ``Phi^+ = Phi^T A`` (paper Eq. 4, whose P^T
  is our Pi).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def nearest_neighbors(
    query: np.ndarray, data: np.ndarray, chunk: int | None = None, threads: int | None = None
) -> np.ndarray:
    """Index of the nearest row of ``data`` for every row of ``query`` (Euclidean).

    Dense BLAS in chunks (``argmin_i ||d_i||^2 - 2 q.d_i``, in float32), which beats kd-trees
    beyond ~10 dimensions. ``query`` is ``(q, d)``, ``data`` ``(p, d)``; returns ``(q,)`` int64. Memory is
    bounded by ``chunk * p`` floats (default: about 4 MB) beyond float32 copies of the inputs.
    """
    from .threads import in_row_blocks, threads_for_product

    # float32 halves the time of the product; the ranking is unaffected except for near-ties.
    query = np.ascontiguousarray(query, dtype=np.float32)
    data = np.ascontiguousarray(data, dtype=np.float32)
    q, p = len(query), len(data)
    d = query.shape[1]
    if chunk is None:
        chunk = max(64, int(1_000_000 // max(p, 1)))  # ~4 MB score blocks stay in cache for the argmin
    # One GEMM gives the scores ||d_i||^2 - 2 q.d_i: [q, 1] . [-2 d_i, ||d_i||^2] (no extra passes over
    # each score block, ~30% faster at 150k x 5k), in row blocks of ``chunk`` queries.
    aug_q = np.empty((q, d + 1), dtype=np.float32)
    aug_q[:, :d] = query
    aug_q[:, d] = 1.0
    aug_d = np.empty((d + 1, p), dtype=np.float32)
    aug_d[:d] = -2.0 * data.T
    aug_d[d] = np.einsum("ij,ij->i", data, data)
    out = np.empty(q, dtype=np.int64)
    nthreads = threads if threads is not None else threads_for_product(q, p, d)

    def rows(first: int, last: int) -> None:
        for start in range(first, last, chunk):
            stop = min(start + chunk, last)
            out[start:stop] = (aug_q[start:stop] @ aug_d).argmin(axis=1)

    in_row_blocks(q, rows, nthreads, min_rows=chunk)
    return out


def knn_search(
    query: np.ndarray, data: np.ndarray, k: int, chunk: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest rows of ``data`` for each row of ``query``, by chunked dense BLAS.

    Returns ``(indices (q, k) int64, squared distances (q, k))``, sorted by distance. Memory is
    bounded by ``chunk * p`` floats.
    """
    from .threads import blas_threads, threads_for_product

    query = np.ascontiguousarray(query, dtype=np.float64)
    data = np.ascontiguousarray(data, dtype=np.float64)
    q, p = len(query), len(data)
    k = int(min(k, p))
    if chunk is None:
        chunk = max(1, int(8_000_000 // max(p, 1)))
    sq_d = np.einsum("ij,ij->i", data, data)
    sq_q = np.einsum("ij,ij->i", query, query)
    idx = np.empty((q, k), dtype=np.int64)
    dist = np.empty((q, k))
    with blas_threads(threads_for_product(q, p, query.shape[1])):
        for start in range(0, q, chunk):
            stop = min(start + chunk, q)
            scores = query[start:stop] @ data.T
            scores *= -2.0
            scores += sq_d
            if k < p:
                part = np.argpartition(scores, k - 1, axis=1)[:, :k]
            else:
                part = np.broadcast_to(np.arange(p), (stop - start, p)).copy()
            vals = np.take_along_axis(scores, part, axis=1)
            order = np.argsort(vals, axis=1)
            idx[start:stop] = np.take_along_axis(part, order, axis=1)
            dist[start:stop] = np.maximum(np.take_along_axis(vals, order, axis=1) + sq_q[start:stop, None], 0)
    return idx, dist


def p2p_to_fmap(p2p: np.ndarray, evecs_M: np.ndarray, evecs_N: np.ndarray, mass_N: np.ndarray | None) -> np.ndarray:
    """Functional map ``C = Phi_N^+ Pi Phi_M`` of a pointwise map, shape ``(k_N, k_M)``.

    ``p2p`` indexes rows of ``evecs_M`` for every row of ``evecs_N``. With ``mass_N`` given,
    ``Phi_N^+ = Phi_N^T A_N`` (full, A-orthonormal basis); with None, the least-squares
    pseudo-inverse of ``evecs_N`` (for a subsampled basis).
    """
    from .threads import matmul

    pulled = evecs_M[p2p]
    if mass_N is None:
        return np.linalg.lstsq(evecs_N, pulled, rcond=None)[0]
    return matmul(evecs_N.T, mass_N[:, None] * pulled)


def resize_fmap(C: np.ndarray, k_N: int, k_M: int) -> np.ndarray:
    """``C`` truncated or zero-padded to ``(k_N, k_M)`` (a new array; the leading block is kept)."""
    out = np.zeros((k_N, k_M))
    a, b = min(k_N, C.shape[0]), min(k_M, C.shape[1])
    out[:a, :b] = C[:a, :b]
    return out


def fmap_to_p2p(
    C: np.ndarray, evecs_M: np.ndarray, evecs_N: np.ndarray, direction: str = "adjoint"
) -> np.ndarray:
    """Pointwise map (over target vertices) from a functional map ``C`` (k_N x k_M).

    ``direction="adjoint"`` (ZoomOut's form): target j gets the source i minimising
    ``||Phi_N[j] - (Phi_M C^T)[i]||``. ``direction="pushforward"`` (the paper's Eq. 11): the
    source i minimising ``||(Phi_N C)[j] - Phi_M[i]||``. They agree when C is orthogonal.
    """
    kN, kM = C.shape
    if direction == "adjoint":
        return nearest_neighbors(evecs_N[:, :kN], evecs_M[:, :kM] @ C.T)
    if direction == "pushforward":
        return nearest_neighbors(evecs_N[:, :kN] @ C, evecs_M[:, :kM])
    raise ValueError(f"unknown direction {direction!r}")


#: A map has collapsed when its image holds fewer than this fraction of the source vertices it could
#: reach, ``min(matched target vertices, source vertices)`` (and fewer than 2). Honest maps between
#: whole shapes reach 0.6-0.9 of that (FAUST_r: ZoomOut 0.77, IFM 0.86, also between 500 and 150k
#: vertices, where every target vertex of the coarse side lands on its own source vertex); the maps of
#: non-finite, zero or constant functional maps reach a handful of vertices. 1 % leaves a margin of
#: ~70x below honest maps and still accepts a partial target that covers 1 % of the source.
COLLAPSE_FRACTION = 0.01
#: Maps that could reach fewer source vertices than this are too small to judge.
COLLAPSE_MIN_REACH = 10


def check_functional_map(C: np.ndarray, what: str = "the functional map", fix: str = "",
                         min_rank: int = 1) -> None:
    """Raise :class:`~corrkit.errors.DegenerateMapError` if ``C`` is non-finite, zero or of too low rank.

    With ``min_rank=2`` a rank-1 ``C`` (numerically: second singular value below 1e-9 of the first)
    is rejected: it sends every function to a multiple of one function, as the functional map of a
    constant pointwise map does (``rank(Phi_N^+ Pi Phi_M) <= rank(Pi)``, the number of source
    vertices hit), so a refinement started from it has nothing to go on.
    """
    from .errors import DegenerateMapError

    C = np.asarray(C)
    if C.size == 0 or not np.isfinite(C).all():
        bad = int(C.size - np.isfinite(C).sum())
        raise DegenerateMapError(f"{what} has {bad} NaN or infinite entries of {C.size}", fix=fix)
    if not np.any(C):
        raise DegenerateMapError(f"{what} is zero, so it carries no correspondence", fix=fix)
    if min_rank >= 2 and min(C.shape) >= 2:
        sv = np.linalg.svd(np.asarray(C, dtype=np.float64), compute_uv=False)
        rank = int((sv > 1e-9 * sv[0]).sum())
        if rank < min_rank:
            raise DegenerateMapError(f"{what} has rank {rank}: it sends every function to multiples of "
                                     f"{'one function' if rank == 1 else f'{rank} functions'}, as the "
                                     "map of a constant pointwise map does", fix=fix)


def collapse(p2p: np.ndarray, n_source: int) -> tuple[int, int, int]:
    """``(matched, distinct, required)`` of a pointwise map ``p2p`` (target -> source, -1: unmatched).

    ``matched`` target vertices have a source vertex, ``distinct`` source vertices are hit, and
    ``required`` is the fewest distinct ones a map that has not collapsed hits (0: too small to
    judge); see :data:`COLLAPSE_FRACTION`.
    """
    p2p = np.asarray(p2p)
    hit = p2p[p2p >= 0]
    reach = min(len(hit), int(n_source))
    distinct = int(np.unique(hit).size)
    required = 0 if reach < COLLAPSE_MIN_REACH else max(2, int(np.ceil(COLLAPSE_FRACTION * reach)))
    return len(hit), distinct, required


def check_not_collapsed(p2p: np.ndarray, n_source: int, what: str = "the map", fix: str = "") -> None:
    """Raise :class:`~corrkit.errors.DegenerateMapError` if ``p2p`` (target -> source) has collapsed.

    Only matched target vertices (``p2p >= 0``) count; see :func:`collapse` for the rule.
    """
    from .errors import DegenerateMapError

    matched, distinct, required = collapse(p2p, n_source)
    if distinct < required:
        raise DegenerateMapError(
            f"{what} collapsed: its {matched} matched target vertices go to only {distinct} of the "
            f"{n_source} source vertices (a usable map reaches at least {required})", fix=fix)


class InitialMap:
    """The output of an initialiser: a functional map ``C``, optionally with its pointwise map.

    ``p2p`` may be given, or computed on first access by ``dense`` (refiners that make their own
    pointwise map from ``C`` never pay for it: at 150k x 5k vertices that search costs seconds).
    """

    def __init__(self, C: np.ndarray, p2p: np.ndarray | None = None, info: dict[str, Any] | None = None,
                 dense: Callable[[], np.ndarray] | None = None):
        self.C = C
        self._p2p = p2p
        self._dense = dense
        self.info: dict[str, Any] = {} if info is None else info

    @property
    def p2p(self) -> np.ndarray | None:
        """Pointwise map over every target vertex (computed on first access if lazy), or None."""
        if self._p2p is None and self._dense is not None:
            self._p2p, self._dense = self._dense(), None
        return self._p2p

    @p2p.setter
    def p2p(self, value: np.ndarray | None) -> None:
        self._p2p, self._dense = value, None

    def __repr__(self) -> str:
        lazy = self._p2p is None and self._dense is not None
        state = "lazy" if lazy else ("set" if self._p2p is not None else "none")
        return f"InitialMap(C={self.C.shape}, p2p={state})"


class _LazyEnergy:
    """The ``energy`` field of :class:`RefineState`: a plain float, or computed by ``_energy()`` when first read.

    A refiner whose energy costs a product per step (IFM's Eq. 6: 0.09 s of a 0.75 CPU s re-match
    at 5k vertices) passes ``_energy`` so that a consumer that never reads it (the app's re-match
    after an edit) does not pay for it. Setting ``energy`` drops the pending computation.
    """

    def __get__(self, obj, objtype=None) -> float:
        if obj is None:
            return float("nan")  # the dataclass default
        compute = obj.__dict__.get("_energy")
        if compute is not None:
            obj.__dict__["_energy"] = None
            obj.__dict__["_energy_value"] = float(compute())
        return obj.__dict__.get("_energy_value", float("nan"))

    def __set__(self, obj, value: float) -> None:
        obj.__dict__["_energy"] = None
        obj.__dict__["_energy_value"] = value


@dataclass
class RefineState:
    """What a refiner yields after each step.

    ``step`` counts from 0 (the state before the first update); ``k`` is the basis size in use
    (``k_N, k_M`` may differ, see ``C.shape``); ``p2p`` is the dense pointwise map over all target
    vertices, given as ``_p2p`` or computed on first read via ``_dense`` (a callable) when the refiner
    works on samples; ``energy`` is the refiner's own objective (lower is better), computed on first
    read when the refiner passes ``_energy`` (a callable) instead; ``seconds`` the time the step took.
    ``info["total_steps"]``, when a refiner sets it, is the number of the last step it plans
    (it may stop earlier, with ``final`` set).
    """

    step: int
    k: int
    C: np.ndarray
    energy: float = _LazyEnergy()  # type: ignore[assignment]
    seconds: float = 0.0
    final: bool = False
    info: dict[str, Any] = field(default_factory=dict)
    _p2p: np.ndarray | None = None
    _dense: Callable[[], np.ndarray] | None = None
    _energy: Callable[[], float] | None = None

    @property
    def p2p(self) -> np.ndarray:
        """Dense pointwise map over every target vertex (computed on first access if sampled)."""
        if self._p2p is None:
            if self._dense is None:
                raise ValueError("this state carries no pointwise map")
            self._p2p = self._dense()
        return self._p2p

    @property
    def p2p_or_none(self) -> np.ndarray | None:
        """:attr:`p2p` (computed on first access if sampled), or None for a state that carries no map
        (also one wrapping another state that carries none: its ``_dense`` raises the same error)."""
        try:
            return self.p2p
        except ValueError:
            return None

    @property
    def has_dense(self) -> bool:
        """True if the dense map is already computed (no cost to read)."""
        return self._p2p is not None
