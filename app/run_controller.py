"""Running the matching pipeline step by step on a worker thread (plain Python, no Qt).

A :class:`RunController` (owned by the thread that owns the model; it hands results back through
a dispatcher, see :mod:`.dispatch`) holds at most one active run. The run's worker thread
computes the initial map (or reuses the last one when the shapes, landmarks and initialiser
settings are unchanged), then consumes the refiner's step iterator
(:func:`corrkit.pipeline.refine`) one state at a time. Before each step it waits for a *step
budget*: **Step** adds one, **Run**/**Resume** make it unlimited, **Pause** sets it to zero (the
step in progress finishes and is shown). **Cancel** stops the worker after the step in progress and
the UI forgets the run at once, so the map of the last *completed* step stays. During the initial
map, Cancel stops it at its next checkpoint (:mod:`corrkit.cancel`: between the descriptors'
operator blocks, the hypothesis search's candidates and stages, the confidence probe's IFM* steps);
the search's stages show as notes. Clouds follow the core's ``cloud_normals`` (:mod:`.cloud_choice`:
a second match after the final step). Each step's dense map and metrics (energy, coverage, Dirichlet
smoothness, the mean confidence of :mod:`corrkit.confidence`, mean geodesic error with ground truth)
are computed on the worker; the owning thread only applies them (``SessionModel.set_map``, plot
point), so the UI never waits for the numerics.

Errors per step come from a :class:`corrkit.metrics.GeodesicErrorEvaluator`. It covers every
ground-truth row unless there are more than :attr:`RunController.evaluator_sources` distinct
source vertices; then the steps' values are estimates from evenly chosen rows, and the last step's
errors are computed at every row, so the result's mean is the one :mod:`corrkit.evaluation` defines.

Step 0 is the initial map's state: the first **Step** of a new run computes the initial map and
shows it; every later **Step** is exactly one refiner iteration.
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from psygnal import Signal, SignalGroup

from corrkit.errors import CancelledError, CorrkitError

from .dispatch import Dispatcher
from .run_settings import RunSettings, StepResult, eigenpairs_needed

IDLE, RUNNING, PAUSED, STEPPING = "idle", "running", "paused", "stepping"


@dataclass
class _Run:
    run_id: int
    settings: RunSettings
    source: Any
    target: Any
    landmarks: np.ndarray | None
    init_key: tuple
    init: Any = None
    evaluator: Any = None
    gt: Any = None
    budget: float = 0
    cancelled: bool = False
    cond: threading.Condition = field(default_factory=threading.Condition)
    thread: threading.Thread | None = None
    steps_done: int = 0
    finished: bool = False
    worker_thread_id: int | None = None
    warnings: list[str] = field(default_factory=list)  # raised on the run's thread (thread_warnings)
    warnings_told: int = 0

    def give(self, n: float) -> None:
        with self.cond:
            self.budget = n if math.isinf(n) or n == 0 else self.budget + n
            self.cond.notify_all()

    def cancel(self) -> None:
        with self.cond:
            self.cancelled = True
            self.cond.notify_all()

    def wait_turn(self) -> bool:
        """Block until a step is allowed; False when cancelled."""
        with self.cond:
            while self.budget <= 0 and not self.cancelled:
                self.cond.wait(0.5)
            if self.cancelled:
                return False
            self.budget -= 1
            return True


class RunEvents(SignalGroup):
    """What a :class:`RunController` announces, on the owning thread."""

    run_started = Signal(int, object)  # run id, RunSettings
    init_ready = Signal(int, object, float)  # run id, InitialMap, seconds
    step_computed = Signal(object)  # StepResult, just before its map is set
    step_applied = Signal(object)  # StepResult, after its map was set
    run_finished = Signal(int, object)  # run id, last StepResult or None
    run_failed = Signal(int, str)
    note = Signal(int, str)  # run id, a line about what the run is doing (e.g. waiting for an eigenbasis)
    warnings = Signal(int, object)  # run id, the texts of every warning the run raised so far (list of str)
    run_cancelled = Signal(int, object)  # run id, last StepResult or None
    mode = Signal(str)
    stale = Signal(bool)


class RunController:
    """Run / Step / Pause / Resume / Cancel / Reset for the pipeline of one :class:`SessionModel`."""

    #: At most this many distinct ground-truth source vertices get distance rows for the per-step errors.
    evaluator_sources = 2000

    def __init__(self, model, dispatcher: Dispatcher):
        self.events = RunEvents()
        self._post = dispatcher.post
        self.model = model
        self.active: _Run | None = None
        self.mode = IDLE
        self.next_run_id = 1
        self.last: StepResult | None = None  # last applied step (any run)
        self.last_settings: RunSettings | None = None
        self.history: list[dict[str, Any]] = []  # metric rows of every run, in order
        self.ui_seconds: list[float] = []  # GUI-thread time of each step update
        self.init_cache: tuple[tuple, Any] | None = None  # (key, InitialMap)
        self._evaluator: tuple[tuple, Any] | None = None
        self._stale = False
        model.events.pair.connect(self._on_pair_changed)
        model.events.landmarks.connect(self._update_stale)
        model.events.ground_truth.connect(self._forget_evaluator)

    def _forget_evaluator(self) -> None:
        self._evaluator = None

    # --- keys ---------------------------------------------------------------------------------
    def _landmarks_clean(self) -> np.ndarray | None:
        m = self.model
        if not m.landmarks:
            return None
        return np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1)

    def _init_key(self, settings: RunSettings) -> tuple:
        m = self.model
        lms = self._landmarks_clean()
        return (id(m.source), id(m.target), settings.initialiser, tuple(sorted(settings.init_params.items())),
                None if lms is None else tuple(map(tuple, lms.tolist())), settings.cloud_normals)

    def landmark_key(self) -> tuple:
        """The current landmarks (cleaned) as a hashable key."""
        lms = self._landmarks_clean()
        return () if lms is None else tuple(map(tuple, lms.tolist()))

    @property
    def stale(self) -> bool:
        """True when the landmarks changed after the initial map of the shown result was computed."""
        return self._stale

    def _update_stale(self) -> None:
        key = self.init_cache[0] if self.init_cache is not None else None
        stale = key is not None and (key[4] or ()) != self.landmark_key()
        if stale != self._stale:
            self._stale = stale
            self.events.stale.emit(stale)

    # --- commands (GUI thread) ------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """True while a run is active (running, stepping or paused)."""
        return self.active is not None

    def _set_mode(self, mode: str) -> None:
        if mode != self.mode:
            self.mode = mode
            self.events.mode.emit(mode)

    def run(self, settings: RunSettings | None = None) -> int | None:
        """Run to the end (a new run with ``settings`` unless one is paused or stepping: then resume)."""
        if self.active is None:
            if settings is None:
                raise CorrkitError("nothing to resume", fix="Press Run with a refiner chosen.")
            self._start(settings, math.inf)
        else:
            self.active.give(math.inf)
        self._set_mode(RUNNING)
        return self.active.run_id if self.active else None

    def resume(self) -> None:
        """Continue a paused run to the end."""
        if self.active is not None:
            self.active.give(math.inf)
            self._set_mode(RUNNING)

    def step(self, settings: RunSettings | None = None) -> int | None:
        """Exactly one more state: the initial map for a new run, then one refiner iteration."""
        if self.active is None:
            if settings is None:
                raise CorrkitError("nothing to step", fix="Choose a refiner first.")
            self._start(settings, 1)
        elif self.mode == RUNNING:
            return self.active.run_id
        else:
            self.active.give(1)
        self._set_mode(STEPPING)
        return self.active.run_id

    def pause(self) -> None:
        """Stop after the step in progress (its result is still shown)."""
        if self.active is not None:
            self.active.give(0)
            self._set_mode(PAUSED)

    def cancel(self) -> None:
        """Stop the run; the UI forgets it now, and the map of the last completed step stays."""
        run = self.active
        if run is None:
            return
        run.cancel()
        self.active = None
        self._set_mode(IDLE)
        self.events.run_cancelled.emit(run.run_id, self.last if self.last and self.last.run_id == run.run_id else None)

    def reset(self) -> None:
        """Cancel any run and show the initial map again (the next run starts from it)."""
        self.cancel()
        if self.init_cache is not None and self.init_cache[0] == self._current_init_key_or_none():
            init = self.init_cache[1]
            if init.p2p is not None and self.model.has_pair:
                self.model.set_map(init.p2p, "initial map")
        self.last = None

    def _current_init_key_or_none(self):
        if self.last_settings is None or not self.model.has_pair:
            return None
        return self._init_key(self.last_settings)

    def reinitialise(self, settings: RunSettings) -> int | None:
        """Forget the initial map, cancel any run and compute a new initial map (one Step)."""
        self.cancel()
        self.init_cache = None
        self._update_stale()
        return self.step(settings)

    def shutdown(self) -> None:
        """Cancel for good (window closing)."""
        self.cancel()

    # --- worker --------------------------------------------------------------------------------
    def _start(self, settings: RunSettings, budget: float) -> None:
        m = self.model
        if not m.has_pair:
            raise CorrkitError("no shapes are loaded", fix="Open a pair first (File > Open pair).")
        key = self._init_key(settings)
        init = self.init_cache[1] if self.init_cache is not None and self.init_cache[0] == key else None
        gt = m.gt
        ev_key = (id(m.source), id(gt))
        evaluator = self._evaluator[1] if self._evaluator is not None and self._evaluator[0] == ev_key else None
        run = _Run(self.next_run_id, settings, m.source, m.target, self._landmarks_clean(), key, init=init,
                   evaluator=evaluator, gt=gt, budget=budget)
        self.next_run_id += 1
        self.active = run
        self.last_settings = settings
        run.thread = threading.Thread(target=self._work, args=(run,), name=f"corrkit-run-{run.run_id}", daemon=True)
        self.events.run_started.emit(run.run_id, settings)
        run.thread.start()

    def _work(self, run: _Run) -> None:
        """The run's thread: every warning it raises is collected and relayed (a GUI user never sees stderr)."""
        from corrkit.thread_warnings import thread_warnings

        with thread_warnings() as caught:
            run.warnings = caught
            try:
                self._steps(run)
            finally:
                self._relay_warnings(run)

    def _relay_warnings(self, run: _Run) -> None:
        """Post the run's warnings when there are new ones (worker thread)."""
        if len(run.warnings) > run.warnings_told:
            run.warnings_told, texts = len(run.warnings), list(run.warnings)
            self._post(lambda: self._on_warnings(run.run_id, texts))

    def _steps(self, run: _Run) -> None:
        from functools import partial

        from corrkit.cancel import cancellable
        from corrkit.confidence import map_confidence
        from corrkit.metrics import GeodesicErrorEvaluator, step_metrics
        from corrkit.pipeline import initial_map, refine
        from corrkit.threads import blas_threads

        from .cloud_choice import run_plan, with_choice

        run.worker_thread_id = threading.get_ident()
        s = run.settings
        post = self._post
        note = lambda text: post(partial(self._on_note, run.run_id, text))  # noqa: E731
        try:
            # the shapes of the cloud-normals setting, every eigenbasis ready (the model's from a child process)
            plan = run_plan(run.init, run.source, run.target, eigenpairs_needed(s), lambda: run.cancelled, note,
                            s.cloud_normals)
            S, T = plan.source, plan.target
            with blas_threads(1):
                if run.init is None:
                    t0 = time.perf_counter()

                    # a Cancel stops the initial map (descriptors, hypothesis search) at its next checkpoint
                    with cancellable(lambda: run.cancelled, lambda text, _fraction: note(text)):
                        init = initial_map(S, T, run.landmarks, s.initialiser, s.init_params)
                    init.info["cloud_plan"] = plan  # a later run from this initial map matches the same shapes
                    run.init = init
                    post(partial(self._on_init, run.run_id, init, run.init_key, time.perf_counter() - t0))
                    self._relay_warnings(run)
                if run.cancelled:  # cancelled during the initial map: no evaluator, no refiner to set up
                    return
                if run.gt is not None and run.evaluator is None:
                    run.evaluator = GeodesicErrorEvaluator(run.source, run.gt.source, run.gt.target,
                                                           max_sources=self.evaluator_sources)
                rows = run.gt.n_rows if run.gt is not None else 0
                exact = run.evaluator is not None and len(run.evaluator.lines) == rows
                iterator = refine(S, T, run.init, s.refiner, s.refine_params)
                previous = run.init.p2p
                while True:
                    if not run.wait_turn():
                        return
                    t0 = time.perf_counter()
                    step = next(iterator, None)
                    if step is None:
                        post(partial(self._on_finished, run.run_id))
                        return
                    # the step, then (cloud normals "choose") after the final one the PCA of 12's map if kept
                    for state, S, T in with_choice(plan, step, run.landmarks, s, lambda: run.cancelled, note):
                        p2p = state.p2p_or_none  # (a state without a map shows the previous one)
                        p2p = previous if p2p is None else np.asarray(p2p, dtype=np.int64)
                        previous = p2p
                        row = step_metrics(state, p2p, run.source, run.target, run.evaluator, run=run.run_id,
                                           label=s.label)
                        # a refiner on samples computes its energy on the samples (its own plot series)
                        row["energy_sampled"] = "p2p_samples" in state.info
                        confidence = None
                        if p2p is not None:  # quality without ground truth, for the plot and the colours
                            confidence = map_confidence(S, T, p2p, state.C, run.landmarks)
                            row["confidence"] = float(np.mean(confidence))
                        errors, errors_exact = None, False
                        if run.evaluator is not None and p2p is not None:
                            errors, errors_exact = run.evaluator.errors(p2p), exact
                            if state.final and not exact:
                                errors, errors_exact = self._all_row_errors(run, p2p), True
                                # the plot, its caption and the exported metrics give the result line's mean
                                row["mean_error"] = float(np.mean(errors))
                        if run.cancelled:
                            return
                        self._relay_warnings(run)
                        post(partial(self._on_step, StepResult(run.run_id, state, p2p, row, time.perf_counter() - t0,
                                                               errors, errors_exact, rows, confidence, (S, T))))
                    if step.final:
                        post(partial(self._on_finished, run.run_id))
                        return
        except CancelledError:
            return  # the UI forgot the run when Cancel was pressed (cancel()); nothing to report
        except CorrkitError as exc:
            post(partial(self._on_failed, run.run_id, str(exc), ""))
        except Exception as exc:  # noqa: BLE001 - report, never crash the UI
            post(partial(self._on_failed, run.run_id, f"{type(exc).__name__}: {exc}", traceback.format_exc()))

    @staticmethod
    def _all_row_errors(run: _Run, p2p: np.ndarray) -> np.ndarray:
        """The map's errors at every ground-truth row (the evaluator had only some of them)."""
        from corrkit.errors import CancelledError

        from .geodesic import map_errors

        def check(_fraction: float) -> None:
            if run.cancelled:
                raise CancelledError()

        try:
            return map_errors(run.source, run.gt.source, run.gt.target, p2p, progress=check)
        except CancelledError:
            return np.zeros(0)

    # --- results (GUI thread) --------------------------------------------------------------------
    def _mine(self, run_id: int) -> bool:
        return self.active is not None and self.active.run_id == run_id

    def _on_init(self, run_id: int, init, key: tuple, seconds: float) -> None:
        if not self._mine(run_id):
            return
        self.init_cache = (key, init)
        if self.active.evaluator is not None:
            self._evaluator = ((id(self.model.source), id(self.model.gt)), self.active.evaluator)
        self._update_stale()
        self.events.init_ready.emit(run_id, init, seconds)

    def _on_note(self, run_id: int, text: str) -> None:
        if self._mine(run_id):
            self.events.note.emit(run_id, text)

    def _on_warnings(self, run_id: int, texts: list[str]) -> None:
        if run_id == self.next_run_id - 1:  # the latest run, running or just ended (its last warnings count too)
            self.events.warnings.emit(run_id, texts)

    def _on_step(self, res: StepResult) -> None:
        if not self._mine(res.run_id):
            return  # a cancelled or superseded run
        t0 = time.perf_counter()
        run = self.active
        run.steps_done += 1
        if run.evaluator is not None:
            self._evaluator = ((id(self.model.source), id(run.gt)), run.evaluator)
        self.last = res
        self.history.append(res.metrics)
        if res.p2p is not None:
            if res.shapes is not None:  # a re-match after a landmark edit matches the shapes of this map
                from .cloud_choice import remember_shown

                remember_shown(run.source, run.target, run.settings.cloud_normals, res.shapes)
            self.events.step_computed.emit(res)
            st = res.state
            self.model.set_map(res.p2p, f"{run.settings.label or run.settings.refiner}, step {st.step}, k = {st.k}")
        self.events.step_applied.emit(res)
        if self.mode == STEPPING and run.budget <= 0:
            self._set_mode(PAUSED)
        self.ui_seconds.append(time.perf_counter() - t0)

    def _on_finished(self, run_id: int) -> None:
        if not self._mine(run_id):
            return
        run = self.active
        run.finished = True
        self.active = None
        self._set_mode(IDLE)
        self.events.run_finished.emit(run_id, self.last if self.last and self.last.run_id == run_id else None)

    def _on_failed(self, run_id: int, message: str, details: str) -> None:
        if not self._mine(run_id):
            return
        self.active = None
        self._set_mode(IDLE)
        if details:
            import sys

            print(details, file=sys.stderr)
        self.events.run_failed.emit(run_id, message)

    def _on_pair_changed(self) -> None:
        self.cancel()
        self.init_cache = None
        self._evaluator = None
        self.last = None
        self._update_stale()

    def runs_rows(self, run_id: int) -> list[dict[str, Any]]:
        """The metric rows of one run."""
        return [r for r in self.history if r["run"] == run_id]
