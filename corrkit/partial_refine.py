"""ZoomOut and IFM aware of partiality (see :mod:`corrkit.partial`).

Three changes to the complete-shape refiners, the same in both:

- **slanted sizes**: at each step with ``k`` functions on the part, the full shape uses
  ``ceil(k / r)`` (a rectangular ``C``, :meth:`corrkit.partial.Partiality.sizes`);
- **the part indicator** ``eta`` on the full shape, updated after every pointwise step from where
  the part's points land (:class:`corrkit.partial.PartIndicator`; for a partial source, from each
  source point's nearest target in the spectral embedding), is used by the functional map fit (a
  partial source's map is fitted on the target vertices under ``eta`` only) and, in IFM, as the
  Sinkhorn marginal of the full shape (partial transport: the full shape's vertices outside the
  part carry almost no mass, so the part is not spread over the whole shape);
- **unmatched vertices**: a partial source's states carry ``-1`` for the target vertices outside
  ``eta``.

Everything is computed in the full shape's unit area (:class:`corrkit.partial.CommonScale`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np

from .maps import InitialMap, RefineState, nearest_neighbors, p2p_to_fmap, resize_fmap
from .partial import Partiality, PartIndicator, common_scale, mark_unmatched
from .wavelet_loop import WaveletBases, WaveletLoop, embeddings


class PartTracker:
    """The part indicator of a pair on working vertex sets (all vertices, or samples)."""

    def __init__(self, partiality: Partiality, source, target, init: InitialMap | None):
        self.partiality = partiality
        self.source, self.target = source, target
        full = target if partiality.side == "source" else source
        self.indicator = PartIndicator(full, partiality.ratio)
        given = None if init is None else init.info.get("indicator")
        if given is not None and len(given) == full.n_vertices:
            self.indicator.mask = np.asarray(given, dtype=bool).copy()

    @property
    def mask(self) -> np.ndarray:
        """The current indicator, bool over the full shape's vertices."""
        return self.indicator.mask

    def update(self, X: np.ndarray, Y: np.ndarray, p2p: np.ndarray, idx_M: np.ndarray | None,
               idx_N: np.ndarray | None) -> None:
        """Update from a pointwise step between target rows ``X`` and source rows ``Y``.

        ``idx_M``/``idx_N`` are the working vertices (None: all vertices).
        """
        if self.partiality.side == "target":  # full source: where the target's points land
            full, part = self.source, self.target
            land = p2p if idx_M is None else idx_M[p2p]
            weight = part.mass if idx_N is None else part.mass[idx_N]
        else:  # full target: the nearest target point of every source point
            full, part = self.target, self.source
            back = nearest_neighbors(Y, X)
            land = back if idx_N is None else idx_N[back]
            weight = part.mass if idx_M is None else part.mass[idx_M]
        hits = np.bincount(land, weights=weight, minlength=full.n_vertices)
        self.indicator.update(hits)

    def target_weights(self, idx_N: np.ndarray | None) -> np.ndarray | None:
        """0/1 weights of the working target rows in the functional map fit (None: all count)."""
        if self.partiality.side != "source":
            return None
        m = self.mask if idx_N is None else self.mask[idx_N]
        return m.astype(np.float64)

    def marks(self) -> np.ndarray | None:
        """The target vertices that have a counterpart (partial source), else None."""
        return self.mask.copy() if self.partiality.side == "source" else None


def marked_state(state: RefineState, tracker: PartTracker) -> RefineState:
    """A copy of ``state`` whose dense map has ``-1`` outside the part (a partial source)."""
    marks = tracker.marks()
    info = dict(state.info, partial=tracker.partiality.side, part_area=tracker.partiality.ratio)
    if marks is None:  # the dense map read through the original state, so it is computed once
        if state.has_dense:
            return RefineState(state.step, state.k, state.C, state.energy, state.seconds, state.final, info,
                               _p2p=state.p2p)
        return RefineState(state.step, state.k, state.C, state.energy, state.seconds, state.final, info,
                           _dense=lambda: state.p2p)
    info["unmatched"] = int((~marks).sum())
    return RefineState(state.step, state.k, state.C, state.energy, state.seconds, state.final, info,
                       _dense=lambda: mark_unmatched(state.p2p, marks))


def partial_schedule(partiality: Partiality, k0: int, k_step: int, k_max: int, n_M: int,
                     n_N: int) -> list[tuple[int, int]]:
    """Sizes ``(k_N, k_M)`` for ``k = k0, k0 + k_step, ..., k_max`` functions on the part."""
    from .ifm import ifm_schedule

    available = n_N if partiality.side == "source" else n_M
    return [partiality.sizes(k, available) for k, _ in ifm_schedule(k0, k_step, k_max)]


# ---------------------------------------------------------------------------------------------
# ZoomOut
# ---------------------------------------------------------------------------------------------


def partial_zoomout(source, target, init: InitialMap, partiality: Partiality, k_max: int = 100, k_step: int = 1,
                    samples: int | None = None, seed: int = 0, landmark_weight: float = 1.0) -> Iterator[RefineState]:
    """ZoomOut (Melzi et al. 2019) with slanted sizes, the part indicator and ``-1`` marks.

    Landmarks (``init.info["landmarks"]``) are pinned and steer every step as in
    :func:`corrkit.refine.zoomout_refiner` (:mod:`corrkit.constraints`). Every state's
    ``info["partial_ratio"]`` is the area ratio used.
    """
    yield from with_ratio(
        _partial_zoomout(source, target, init, partiality, k_max, k_step, samples, seed, landmark_weight),
        partiality.ratio)


def _partial_zoomout(source, target, init: InitialMap, partiality: Partiality, k_max: int, k_step: int,
                     samples: int | None, seed: int, landmark_weight: float) -> Iterator[RefineState]:
    """One pass of :func:`partial_zoomout`."""
    from .constraints import LandmarkConstraints
    from .refine import SpectralPair, _embedding_residual

    t0 = time.perf_counter()
    M, N = common_scale(source, target, partiality)
    k0 = min(init.C.shape)
    schedule = partial_schedule(partiality, k0, k_step, k_max, M.n_vertices, N.n_vertices)
    kN_all, kM_all = max(s[0] for s in schedule), max(s[1] for s in schedule)
    pair = SpectralPair(M, N, kM_all, samples, seed, k_max_N=kN_all,
                        landmarks=LandmarkConstraints.from_init(M, N, init, landmark_weight))
    tracker = PartTracker(partiality, M, N, init)
    total = len(schedule)

    def match(C: np.ndarray) -> np.ndarray:
        X, Y = embeddings(C, pair.phi_M, pair.phi_N, "adjoint")
        if pair.lm_work is None:
            p2p = nearest_neighbors(X, Y)
        else:
            p2p, pair.residuals = pair.lm_work.match(X, Y, C.shape[0], nearest_neighbors)
        tracker.update(X, Y, p2p, pair.idx_M, pair.idx_N)
        return p2p

    def fit(p2p: np.ndarray, kN: int, kM: int) -> np.ndarray:
        w = tracker.target_weights(pair.idx_N)
        rows = pair.phi_M[p2p, :kM]
        if pair.mass_N is None:  # samples: least squares on the rows that count
            keep = slice(None) if w is None else w > 0
            return np.linalg.lstsq(pair.phi_N[keep, :kN], rows[keep], rcond=None)[0]
        weight = pair.mass_N if w is None else pair.mass_N * w
        return pair.phi_N[:, :kN].T @ (weight[:, None] * rows)

    C = resize_fmap(np.asarray(init.C, float), *schedule[0])
    p2p = match(C)
    state = pair.state(0, max(C.shape), C, p2p, _embedding_residual(C, pair, p2p), time.perf_counter() - t0,
                       total_steps=total, k_N=C.shape[0], k_M=C.shape[1])
    yield marked_state(state, tracker)
    for step, (kN, kM) in enumerate(schedule[1:] or schedule, start=1):
        t0 = time.perf_counter()
        C = fit(p2p, kN, kM)
        p2p = match(C)
        final = step == max(len(schedule) - 1, 1)
        state = pair.state(step, max(kN, kM), C, p2p, _embedding_residual(C, pair, p2p), 0.0, final=final,
                           total_steps=total, k_N=kN, k_M=kM)
        out = marked_state(state, tracker)
        if final:
            out.p2p  # noqa: B018 - dense recovery timed in the last step
        out.seconds = time.perf_counter() - t0
        yield out


# ---------------------------------------------------------------------------------------------
# IFM
# ---------------------------------------------------------------------------------------------


class PartialBases(WaveletBases):
    """:class:`~corrkit.wavelet_loop.WaveletBases` whose marginals and fit follow a :class:`PartTracker`."""

    tracker: PartTracker

    def marginals(self, dense: bool):
        a, b = super().marginals(dense)
        p = self.pair
        idx_M = None if dense or not self.sampled else p.idx_M
        idx_N = None if dense or not self.sampled else p.idx_N
        if self.tracker.partiality.side == "target":  # the source is full: its mass is the part's
            b = (np.ones(len(idx_M)) if b is None else b) * self.tracker.indicator.weights(idx_M)
            a = np.ones(len(idx_N)) if a is None else a
        else:
            a = (np.ones(len(idx_N)) if a is None else a) * self.tracker.indicator.weights(idx_N)
            b = np.ones(len(idx_M)) if b is None else b
        return a, b

    def fmap(self, p2p: np.ndarray, kM: int, kN: int) -> np.ndarray:
        w = self.tracker.target_weights(self.pair.idx_N if self.sampled else None)
        if w is None:
            return super().fmap(p2p, kM, kN)
        return (self.pinv("N", kN) * w[None, :]) @ self.pair.phi_M[p2p, :kM]


class PartialWaveletLoop(WaveletLoop):
    """IFM's loop (:class:`~corrkit.wavelet_loop.WaveletLoop`) for a partial pair; see the module docstring."""

    bases_type = PartialBases

    def __init__(self, source, target, init, schedule, settings, partiality: Partiality, kM_all=None):
        super().__init__(source, target, init, schedule, settings, kM_all)
        self.tracker = tracker = PartTracker(partiality, source, target, init)

        def bases(*args) -> PartialBases:
            made = PartialBases(*args)
            made.tracker = tracker
            return made

        self.bases_type = bases

    def matched(self, X: np.ndarray, Y: np.ndarray, p2p: np.ndarray, dense: bool) -> None:
        if self.smooth_steps and dense and self.bases.sampled:
            return  # the nearest-neighbour start of the smooth steps: keep the indicator of the samples
        sampled = self.bases.sampled and not dense
        p = self.bases.pair
        self.tracker.update(X, Y, p2p, p.idx_M if sampled else None, p.idx_N if sampled else None)

    def __iter__(self) -> Iterator[RefineState]:
        for state in super().__iter__():
            yield marked_state(state, self.tracker)


#: A partial target's IFM result is replaced by its start when the result's geodesic distortion
#: (:class:`corrkit.partial_select.MapDistortion`, no ground truth) exceeds the start's by more than
#: this. IFM raises the distortion of the landmark start by 0.005-0.025 when it improves the map (the
#: start's nearest neighbours in landmark coordinates keep distances by construction), so the gap is
#: absolute, above that offset. On 29 FAUST_r training plane cuts (the gap chosen on the first 20,
#: checked on 9 more) it replaced 3 results, each worse than its start (32.6 -> 30.8 on average);
#: 0.02 replaced 9 (6 wrongly), 0.04 replaced 2 (docs/studies/point_clouds.md, "Refiner variants").
KEEP_START_GAP = 0.03


def keep_better_start(states: Iterator[RefineState], part, full, start: np.ndarray, *,
                      refit: Callable[[np.ndarray, tuple[int, int]], np.ndarray],
                      gap: float = KEEP_START_GAP) -> Iterator[RefineState]:
    """``states`` as they come; the final one replaced by the start map ``start`` (part vertex -> full
    vertex) when its distortion exceeds the start's by more than ``gap``.

    ``refit(p2p, shape)`` gives the replacing state the functional map of the start map at the final
    state's ``C.shape``, so that its ``C`` and ``p2p`` describe one map (the confidence residual and
    the ``C`` export read both). Both scores go to the
    final state's ``info["start_check"]`` (``kept_start`` says which map won).
    """
    from .partial_select import MapDistortion

    for state in states:
        if not state.final:
            yield state
            continue
        scorer = MapDistortion(part, full)
        start_score, final_score = scorer(start), scorer(np.asarray(state.p2p, dtype=np.int64))
        kept = final_score - start_score > gap
        check = {"start": start_score, "final": final_score, "gap": float(gap), "kept_start": bool(kept)}
        if not kept:
            state.info["start_check"] = check
            yield state
            continue
        start_map = np.asarray(start, dtype=np.int64).copy()
        C = refit(start_map, tuple(np.shape(state.C)))
        yield RefineState(state.step, state.k, C, seconds=state.seconds, final=True,
                          info=dict(state.info, start_check=check), _p2p=start_map)


def rematched_boundary(states: Iterator[RefineState], part, full, ratio: float, landmarks,
                       refit: Callable[[np.ndarray, tuple[int, int]], np.ndarray]) -> Iterator[RefineState]:
    """``states`` as they come; the final one's matches of the part's vertices near its cut redone by
    :func:`corrkit.partial_band.boundary_rematch` (a partial target of meshes; ``landmarks`` ``(l, 2)``
    ``[source, target]`` or None). ``refit`` as in :func:`keep_better_start`; the number of vertices
    re-matched goes to ``info["boundary_rematched"]``."""
    from .partial_band import boundary_rematch

    lm = None if landmarks is None or not len(landmarks) else np.asarray(landmarks, dtype=np.int64)
    for state in states:
        if not state.final:
            yield state
            continue
        land, count = boundary_rematch(part, full, np.asarray(state.p2p, dtype=np.int64), ratio,
                                       None if lm is None else lm[:, 1], None if lm is None else lm[:, 0])
        if not count:
            yield state
            continue
        C = refit(land, tuple(np.shape(state.C)))
        yield RefineState(state.step, state.k, C, seconds=state.seconds, final=True,
                          info=dict(state.info, boundary_rematched=count), _p2p=land)


def partial_ifm(source, target, init: InitialMap, partiality: Partiality, k_step: int, k_max: int,
                settings, keep_start: bool = True, boundary: bool = True) -> Iterator[RefineState]:
    """IFM on a partial pair: :class:`PartialWaveletLoop` over the slanted schedule.

    Every state's ``info["partial_ratio"]`` is the area ratio used. ``keep_start``: a partial
    target's result is checked against its start (:func:`keep_better_start`; a start with ``-1`` or
    of another size is not). ``boundary``: then a partial target's vertices near its cut are
    re-matched (:func:`rematched_boundary`; meshes only).
    """
    M, N = common_scale(source, target, partiality)
    k0 = min(int(min(init.C.shape)), k_max)
    schedule = partial_schedule(partiality, k0, k_step, k_max, M.n_vertices, N.n_vertices)
    states = with_ratio(iter(PartialWaveletLoop(M, N, init, schedule, settings, partiality)), partiality.ratio)
    def refit(p2p: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        return p2p_to_fmap(p2p, M.eigenbasis(shape[1])[1], N.eigenbasis(shape[0])[1], N.mass)

    start = init.p2p if keep_start and partiality.side == "target" else None
    if start is not None and len(start) == target.n_vertices and (np.asarray(start) >= 0).all():
        states = keep_better_start(states, target, source, np.asarray(start, dtype=np.int64), refit=refit)
    meshes = not (source.is_point_cloud or target.is_point_cloud)
    if boundary and partiality.side == "target" and meshes:
        states = rematched_boundary(states, target, source, partiality.ratio, init.info.get("landmarks"), refit)
    yield from states


# ---------------------------------------------------------------------------------------------
# Initial maps from dense maps, and the ratio on the states
# ---------------------------------------------------------------------------------------------


def init_from_map(source, target, p2p: np.ndarray, partiality: Partiality, k: int, landmarks) -> InitialMap:
    """A partial :class:`~corrkit.maps.InitialMap` from a dense map, in the scale of ``partiality``.

    ``C = Phi_N^+ Pi Phi_M`` (``k`` functions on the part, ``ceil(k / r)`` on the full shape; a
    partial source's unmatched target vertices, ``-1``, are left out of the fit) and the part
    indicator where the part's vertices land.
    """
    M, N = common_scale(source, target, partiality)
    p2p = np.asarray(p2p, dtype=np.int64)
    kN, kM = partiality.sizes(int(k), N.n_vertices if partiality.side == "source" else M.n_vertices)
    phi_M, phi_N = M.eigenbasis(kM)[1], N.eigenbasis(kN)[1]
    rows = p2p >= 0
    C = phi_N.T @ ((N.mass * rows)[:, None] * phi_M[np.maximum(p2p, 0)])
    if partiality.side == "target":
        indicator = PartIndicator(M, partiality.ratio)
        eta = indicator.update(np.bincount(p2p, weights=N.mass, minlength=M.n_vertices))
    else:
        eta = rows
    info = {"landmarks": landmarks, "partial": {"side": partiality.side, "ratio": partiality.ratio},
            "indicator": eta}
    return InitialMap(C=C, info=info, dense=lambda: p2p)


def with_ratio(states: Iterator[RefineState], ratio: float) -> Iterator[RefineState]:
    """``states`` as they come, each with ``info["partial_ratio"] = ratio`` (the area ratio the run uses).

    The ratio is fixed before the first step, so every state can carry it; none is held back (a
    consumer stepping the iterator, such as the app's Step, gets each state when it is computed).
    """
    for state in states:
        state.info["partial_ratio"] = ratio
        yield state
