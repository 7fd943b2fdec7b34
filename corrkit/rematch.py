"""Re-matching a pair after a landmark edit: the fast map first, then the full method, reusing everything.

A :class:`PairSession` holds one source/target pair and the pipeline's settings (initialiser and
refiner with their parameters). :meth:`PairSession.prepare` computes, once, everything that does
not depend on the landmarks; :meth:`PairSession.rematch` then re-runs the pipeline for a landmark
set and yields a :class:`RematchResult` per stage:

1. ``"fast"``: the initial map with the new landmarks and IFM* (the refiner on farthest-point
   samples, ``fast_params``), whose dense map is ready in about a second at 5k vertices;
2. ``"full"`` (with ``full=True``): the full refiner from the same initial map, which replaces it.

What is reused between edits (each cached per :class:`~corrkit.shape.Shape` object, so two
sessions on the same shapes share it too):

- the eigenbases (``Shape.eigenbasis``), the landmark-free descriptor columns (WKS/HKS, cached
  per shape by :mod:`corrkit.descriptors`) and the descriptors' per-column operators of the
  initial map (:func:`corrkit.fmap.cached_operators`: after an edit only the new landmarks'
  columns are computed);
- the Meyer frames of the wavelet filter (:func:`corrkit.wavelet_loop.cached_frame`, keyed by the
  exact eigenvalues);
- the geodesic solvers and the rows of the landmarks (:func:`corrkit.constraints.landmark_distances`),
  which steer the refiners and give the landmark residuals;
- the farthest-point samples (:func:`corrkit.refine.sample_vertices`);
- the heat factorisation and kd-trees of the smooth steps (:func:`corrkit.smooth_steps.cached_terms`);
- the confidence's anchors, the target's geodesic rows to them and its smoother
  (:mod:`corrkit.confidence`; :meth:`PairSession.prepare_confidence`), so that every confidence
  call after :meth:`PairSession.prepare` solves only the source's rows for the anchors' images.

Warm start: ``warm_start="previous"`` starts from the previous result's functional map (truncated
to the initial size) instead of re-fitting the initial map; see docs/studies/correction.md for when it
helps. ``"init"`` re-fits (measured better after an edit that fixes a wrong region).
``"candidate"`` (the default, :data:`WARM_START`) re-fits too, but offers the previous
functional map to the initialiser's hypothesis search as one more candidate, ranked with the fits
by the same ground-truth-free rank and landmark term (:func:`corrkit.initial.search_candidates`):
a few landmarks cannot tell a map from its mirror image, and without it a correct click could
replace a good map by a mirrored re-fit (docs/studies/rematch11.md). An initialiser without the
search (or more than ``SEARCH_MAX_LANDMARKS`` landmarks) ignores the offer. A caller whose map on
screen did not come from this session (the app after a Run) passes it as ``shown``: without it the
first click after a Run had no previous map to offer (docs/studies/flip13.md).

For a GUI: run :meth:`PairSession.rematch` in a worker thread and pass ``cancel`` (a callable
returning True to stop, e.g. ``threading.Event().is_set``), checked between refiner steps; a
cancelled run stops yielding (the last result yielded stays valid) and :attr:`PairSession.cancelled`
is set. ``on_step(stage, state)`` sees every refiner state (progress, live plots). Nothing here
touches Qt. Example::

    session = PairSession(source, target)          # defaults: fmap + ifm, IFM* with 500 samples
    session.prepare()                               # eigenbases etc., once per pair
    for result in session.rematch(landmarks, full=True, cancel=stop.is_set):
        show(result.p2p, session.confidence(result))   # "fast", then "full"
    next_clicks = session.suggestions(result, 5)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .maps import InitialMap, RefineState

STAGES = ("fast", "full")
#: How :meth:`PairSession.rematch` gets the initial map after an edit (see the module docstring).
WARM_STARTS = ("init", "previous", "candidate")
#: The default warm start: the previous map competes in the re-fit's search (chosen on fresh
#: FAUST_r training pairs, benchmarks/rematch_candidate.py, docs/studies/rematch11.md).
WARM_START = "candidate"
#: The refiner parameters of the fast stage (IFM*: the accelerated variant on 500 samples).
FAST_PARAMS = {"samples": 500}
#: Threads of the initial map and the fast stage. One: at 5k vertices a second thread (two-thread
#: BLAS products, row blocks on a thread pool) gave no shorter map and doubled the CPU seconds
#: (measured on 2 shared cores at load 8: 1.35 vs 0.64 CPU s, 2.99 vs 1.61 s wall, the same map),
#: and in the app the core it leaves free draws the new colours.
FAST_THREADS = 1


@dataclass
class RematchResult:
    """One stage's map after a landmark edit.

    ``stage``: ``"fast"`` or ``"full"``; ``landmarks``: the ``(l, 2)`` cleaned pairs used (or None);
    ``init``: the initial map; ``state``: the refiner's final state (``state.p2p`` is the dense map
    over every target vertex, every landmark pinned); ``timings``: seconds of the ``initial_map``
    (shared by the stages), of this stage's ``refinement``, and ``since_edit`` (from the call of
    :meth:`PairSession.rematch` to this result).
    """

    stage: str
    landmarks: np.ndarray | None
    init: InitialMap
    state: RefineState
    timings: dict[str, float] = field(default_factory=dict)
    history: list[np.ndarray] = field(default_factory=list)  # dense maps of the last states, oldest first

    @property
    def p2p(self) -> np.ndarray:
        """Dense map ``(n,)``: ``p2p[j]`` is the source vertex of target vertex j (cleaned indices)."""
        return self.state.p2p

    @property
    def C(self) -> np.ndarray:
        """The final functional map ``(k_N, k_M)``."""
        return self.state.C

    @property
    def residuals(self) -> np.ndarray | None:
        """Each landmark's residual before pinning (sqrt(area(source)) units), or None without landmarks."""
        return self.state.info.get("landmark_residuals")


class PairSession:
    """A pair being corrected: the pipeline settings and every landmark-independent quantity, reused.

    ``init``/``init_params``: the initialiser plugin (default ``fmap``); ``refiner``/``refine_params``:
    the full method (default ``ifm``); ``fast_params``: parameters overriding ``refine_params`` in
    the fast stage (default :data:`FAST_PARAMS`; None, or a refiner that declares none of them: no
    fast stage, the full method only); ``threads``: the thread budget of the full stage and of
    :meth:`prepare` (None: all cores, as ``corrkit match``); ``fast_threads``: that of the initial
    map and the fast stage (default :data:`FAST_THREADS`, capped by ``threads``). The thread counts
    change no result, only the time.
    """

    def __init__(self, source, target, init: str = "fmap", init_params: Mapping[str, Any] | None = None,
                 refiner: str = "ifm", refine_params: Mapping[str, Any] | None = None,
                 fast_params: Mapping[str, Any] | None = FAST_PARAMS, threads: int | None = None,
                 fast_threads: int | None = FAST_THREADS):
        from .registry import registry

        reg = registry()
        self.source, self.target = source, target
        self.init_spec, self.refine_spec = reg.get("initialiser", init), reg.get("refiner", refiner)
        self.init_values = self.init_spec.resolve(init_params)
        self.full_values = self.refine_spec.resolve(refine_params)
        declared = {q.name for q in self.refine_spec.params}
        fast = {k: v for k, v in (fast_params or {}).items() if k in declared}
        # A refiner without the fast stage's parameters (nn, or one that declares no samples) runs once.
        self.fast_values = self.refine_spec.resolve({**(refine_params or {}), **fast}) if fast else None
        self.threads = threads
        self.fast_threads = fast_threads
        self.cancelled = False
        self.prepared = False
        self.confidence_prepared = False
        self.previous: RematchResult | None = None

    # -- once per pair -----------------------------------------------------------------------------

    def eigenpairs(self) -> int:
        """Eigenpairs each shape needs for both stages (:func:`corrkit.pipeline.eigenpairs_needed`)."""
        from .pipeline import eigenpairs_needed

        count = eigenpairs_needed(self.init_spec, self.init_values, self.refine_spec, self.full_values)
        if self.fast_values is not None:
            count = max(count, eigenpairs_needed(self.init_spec, self.init_values, self.refine_spec,
                                                 self.fast_values))
        return count

    def prepare(self, confidence: bool = True) -> dict[str, float]:
        """Compute what no landmark edit changes; returns seconds per part. Idempotent.

        The eigenbases (from the disk cache when there), the initial map's per-column operators of
        the landmark-free descriptors, the geodesic solvers, the samples and the smooth steps'
        factorisation; with ``confidence`` also :meth:`prepare_confidence` (else it runs at the
        first :meth:`confidence` call: a GUI that wants the first map before it passes False).
        """
        from .threads import blas_threads, thread_budget

        timings: dict[str, float] = {}
        with thread_budget(self.threads):
            t = time.perf_counter()
            k = self.eigenpairs()
            with blas_threads(None):
                for shape in (self.source, self.target):
                    if k:
                        shape.eigenbasis(k)
            timings["eigenbasis"] = time.perf_counter() - t
            with blas_threads(1):
                t = time.perf_counter()
                self._warm_descriptor_operators()
                timings["descriptors"] = time.perf_counter() - t
                t = time.perf_counter()
                self._warm_refiner_caches()
                timings["refiner_setup"] = time.perf_counter() - t
        self.prepared = True
        if confidence:
            timings["confidence"] = self.prepare_confidence()
        return timings

    def prepare_confidence(self) -> float:
        """Compute what every :meth:`confidence` call shares; returns the seconds taken. Idempotent.

        The model's distortion anchors on the target (its farthest-point samples; the landmarks
        join them per call) with their geodesic rows, the source's geodesic solver (its rows, for
        the anchors' images, depend on the map), the target's heat smoother and, on a point-cloud
        target, the fold-over's one-ring triangles (:mod:`corrkit.local_triangles`), all cached
        per shape by :mod:`corrkit.confidence` and :func:`corrkit.constraints.landmark_distances`.
        Without this the first call solves the target's rows (14.9 s at 50k target vertices,
        1.7 s at 5k, against 0.6 and 0.13 s for a call after it); the values are the same.
        """
        from . import confidence as cf
        from .constraints import landmark_distances
        from .threads import blas_threads, thread_budget

        if self.confidence_prepared:
            return 0.0
        t = time.perf_counter()
        with thread_budget(self.threads), blas_threads(1):
            if cf.MODEL.coefficients.get("distortion"):
                landmark_distances(self.target, cf.target_anchors(self.target, cf.ANCHORS))
                landmark_distances(self.source, [0])  # the source's solver (prepare() builds it too)
            # one column through smooth_signals builds the smoother it caches for the target
            cf.smooth_signals(self.target, {"prepare": np.zeros(self.target.n_vertices)})
            if cf.MODEL.coefficients.get("fold"):
                from .local_triangles import shape_triangles

                shape_triangles(self.target)  # a point cloud's one-ring triangles (0.6 s at 5k; a mesh: its faces)
        self.confidence_prepared = True
        return time.perf_counter() - t

    def _warm_descriptor_operators(self) -> None:
        # one plain descriptor fit caches the per-column operators of the landmark-free descriptors,
        # which every later fit (with landmarks, or each hypothesis of the search) reuses; the
        # hypothesis search itself would cost seconds here for a map nobody uses
        values = dict(self.init_values)
        if any(p.name == "search" for p in self.init_spec.params):
            values["search"] = "off"
        self.init_spec.load()(self.source, self.target, None, **values)

    def _warm_refiner_caches(self) -> None:
        from .constraints import landmark_distances
        from .refine import sample_vertices

        for values in (self.fast_values, self.full_values):
            if values and values.get("samples"):
                sample_vertices(self.source, int(values["samples"]), int(values.get("seed", 0)))
                sample_vertices(self.target, int(values["samples"]), int(values.get("seed", 0)) + 1)
        landmark_distances(self.source, [0])  # builds the geodesic solvers
        landmark_distances(self.target, [0])
        if self.full_values.get("smooth_steps"):
            from .smooth_steps import cached_terms

            v = self.full_values
            cached_terms(self.source, self.target, float(v["smooth_weight"]), float(v["smooth_time"]),
                         int(v["smooth_candidates"] or 0))

    # -- per edit ----------------------------------------------------------------------------------

    def shown_fmap(self, p2p: np.ndarray, k: int) -> np.ndarray:
        """The ``(k, k)`` functional map of a dense map ``p2p`` (``(n,)``, cleaned source vertex per
        target vertex): ``Phi_N^T A_N Phi_M[p2p]`` on the shapes' first ``k`` eigenfunctions."""
        from .maps import p2p_to_fmap

        p2p = np.asarray(p2p, dtype=np.int64)
        if p2p.shape != (self.target.n_vertices,) or p2p.min() < 0 or p2p.max() >= self.source.n_vertices:
            raise ValueError(f"the shown map must hold one source vertex per target vertex "
                             f"({self.target.n_vertices}), got shape {p2p.shape}")
        _, phi_M = self.source.eigenbasis(k)
        _, phi_N = self.target.eigenbasis(k)
        return p2p_to_fmap(p2p, phi_M[:, :k], phi_N[:, :k], self.target.mass)

    def _initial(self, landmarks: np.ndarray | None, warm_start: str = "init",
                 shown: np.ndarray | None = None) -> InitialMap:
        from .initial import search_candidates
        from .maps import resize_fmap
        from .pipeline import check_initial_map

        previous = None  # the previous result's functional map at the initial size
        if warm_start in ("previous", "candidate"):
            k0 = int(self.init_values.get("k", 30 if self.previous is None else min(self.previous.init.C.shape)))
            if shown is not None and (np.asarray(shown) < 0).any():
                shown = None  # a map with unmatched vertices (-1) has no functional map to offer
            if shown is not None and (self.previous is None or not np.array_equal(shown, self.previous.p2p)):
                # the map on screen is not this session's last result (a Run's, or one undone back
                # to): it is the map a correct click must not lose, so it is the one offered
                previous = self.shown_fmap(shown, k0)
            elif self.previous is not None:
                previous = resize_fmap(self.previous.C, k0, k0)
        if warm_start == "previous" and previous is not None:
            return InitialMap(previous, info={"landmarks": landmarks, "initialiser": "previous"})
        # offered to the initialiser's hypothesis search, which ranks it with its own fits
        offered = (("previous", previous),) if previous is not None and landmarks is not None else ()
        with search_candidates(*offered):
            init = self.init_spec.load()(self.source, self.target, landmarks, **self.init_values)
        check_initial_map(init, self.init_spec.name)  # the pipeline's degenerate-map guard
        if offered:
            init.info["warm_start"] = "candidate"
        init.info.setdefault("landmarks", landmarks)
        return init

    def rematch(self, landmarks: np.ndarray | None, full: bool = False, warm_start: str = WARM_START,
                cancel: Callable[[], bool] | None = None,
                on_step: Callable[[str, RefineState], None] | None = None,
                shown: np.ndarray | None = None) -> Iterator[RematchResult]:
        """Re-run the pipeline for ``landmarks`` (``(l, 2)`` cleaned ``[source, target]``, or None).

        Yields the ``"fast"`` result (unless the session has no fast stage), then, with ``full``, the
        ``"full"`` one; see the module docstring for ``warm_start``, ``cancel`` and ``on_step``.
        ``shown``: the dense map the user sees, when it may not be this session's last result (after
        a Run of the whole pipeline, an undo, a restore); the warm start then uses its functional map
        (:meth:`shown_fmap`) in place of the last result's (not when it leaves vertices unmatched, -1).
        """
        from .constraints import as_landmarks
        from .threads import blas_threads, thread_budget

        if warm_start not in WARM_STARTS:
            raise ValueError(f"warm_start must be one of {', '.join(map(repr, WARM_STARTS))}, got {warm_start!r}")
        landmarks = as_landmarks(landmarks)
        if landmarks is not None:
            from .landmarks import check_landmarks

            check_landmarks(landmarks, self.source.n_vertices, self.target.n_vertices)
        self.cancelled = False
        stages = [("fast", self.fast_values)] if self.fast_values is not None else []
        if full or not stages:
            stages.append(("full", self.full_values))
        t0 = time.perf_counter()
        with thread_budget(self.threads), thread_budget(self._stage_threads(stages[0][0])), blas_threads(1):
            init = self._initial(landmarks, warm_start, shown)
            init_seconds = time.perf_counter() - t0
        for stage, values in stages:
            if cancel is not None and cancel():
                self.cancelled = True
                return
            result = self._run_stage(stage, values, landmarks, init, init_seconds, t0, cancel, on_step)
            if result is None:
                self.cancelled = True
                return
            self.previous = result
            yield result

    def _stage_threads(self, stage: str) -> int | None:
        """The thread budget of ``stage`` (nested inside ``threads``, which caps it)."""
        return self.fast_threads if stage == "fast" else self.threads

    def _run_stage(self, stage, values, landmarks, init, init_seconds, t0, cancel, on_step) -> RematchResult | None:
        import copy

        from .pipeline import check_final_state, guard_states
        from .threads import blas_threads, thread_budget

        t = time.perf_counter()
        state, history = None, []
        run_init = copy.copy(init)
        run_init.info = dict(init.info)
        with thread_budget(self.threads), thread_budget(self._stage_threads(stage)), blas_threads(1):
            iterator = guard_states(self.refine_spec.load()(self.source, self.target, run_init, **values),
                                    self.source.n_vertices, self.refine_spec.name)
            while True:
                try:
                    state = next(iterator)
                except StopIteration:
                    break
                if on_step is not None:
                    on_step(stage, state)
                if state.has_dense:
                    history = [*history[-3:], state.p2p]
                if cancel is not None and cancel() and not state.final:
                    return None
            if state is None:
                raise RuntimeError(f"refiner {self.refine_spec.name} yielded no state")
            if not state.final:  # a refiner that stopped without marking its last state
                check_final_state(state, self.source.n_vertices, self.refine_spec.name)
            state.p2p  # noqa: B018 - the dense map, inside the timed stage
        if not history or history[-1] is not state.p2p:
            history = [*history[-3:], state.p2p]
        refine_seconds = time.perf_counter() - t
        timings = {"initial_map": init_seconds, "refinement": refine_seconds, "since_edit": time.perf_counter() - t0}
        return RematchResult(stage, landmarks, init, state, timings, history[:-1])

    # -- what the app shows ----------------------------------------------------------------------

    def confidence(self, result: RematchResult) -> np.ndarray:
        """:func:`corrkit.confidence.map_confidence` of a result ``(n,)`` in [0, 1] (1 = reliable)."""
        from .confidence import map_confidence
        from .threads import blas_threads, thread_budget

        self.prepare_confidence()
        with thread_budget(self.threads), blas_threads(1):
            return map_confidence(self.source, self.target, result.p2p, result.C, result.landmarks, result.history)

    def suggestions(self, result: RematchResult, count: int = 5, confidence: np.ndarray | None = None
                    ) -> np.ndarray:
        """:func:`corrkit.suggest.suggest_landmarks` for a result: ``count`` target vertices, most useful first."""
        from .suggest import suggest_landmarks
        from .threads import blas_threads, thread_budget

        conf = self.confidence(result) if confidence is None else confidence
        with thread_budget(self.threads), blas_threads(1):
            return suggest_landmarks(self.target, conf, result.landmarks, count)
