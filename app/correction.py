"""Correcting a map by hand: re-matching after each landmark edit, confidence, suggested landmarks (plain Python).

:class:`Correction` follows the session's undo history. After an edit that changes where the
landmarks are (add, move, delete, load; not a rename), when the shown map was not computed for
these landmarks, it re-runs the pipeline on a worker (:class:`corrkit.rematch.PairSession`, which
keeps every per-shape quantity between edits: eigenbases, descriptor operators, geodesic solvers,
samples, smooth-step factorisations). The first map (IFM*: the refiner on 500 samples) replaces
the shown one as soon as it is ready, then the full method continues and replaces it in turn
(once the GUI thread has applied the first map, or after :data:`HANDOVER_SECONDS`).
Both maps are *attached* to the edit in the undo history (:meth:`SessionModel.commit_map`), so
one undo restores the landmarks and the map that went with them, and redo puts both back. A new
edit cancels the running re-match and starts another; so does undo (its results would belong to
landmarks that are gone). ``auto`` turns this off (the pipeline panel's Run then does it).

Alongside each map it keeps:

- the landmarks' **residuals** before pinning (``state.info["landmark_residuals"]``: how far, in
  units of sqrt(area) of the source, the map would have sent each landmark's target vertex from
  its source vertex), per map and keyed by the pairs' file indices, for the landmark table (an
  undo shows the residuals of the map it brings back);
- the map's **confidence** per target vertex (:func:`corrkit.confidence.map_confidence`), for the
  confidence colours, computed with the map or on request (:meth:`Correction.request_confidence`),
  for the last :data:`KEEP_CONFIDENCE` maps (an undo shows the confidence of the map it brings back);
  the map a re-match or a run step shows gets the one its worker computes, never a second one;
- **suggestions** (:func:`corrkit.suggest.suggest_landmarks`): target vertices where one more
  landmark would help most, computed on request (:meth:`Correction.suggest`, from
  :class:`~.suggestions.LandmarkSuggestions`), most useful first; never a target vertex a partial map
  leaves unmatched (it has no source point to click).

Which map belongs to which landmarks is remembered per map object (:meth:`landmarks_of_map`); a
map set by anything else (a run, a file) counts as made for the landmarks present when it was set.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from psygnal import Signal, SignalGroup

from .dispatch import Dispatcher
from .map_memory import MapMemory
from .model import SessionModel
from .rematch_job import SHOWING, Job, is_due_map
from .suggestions import LandmarkSuggestions
from .tasks import TaskRunner

#: At most this long (s) the worker waits, after handing over the first map, for the GUI thread to
#: apply it before the full method starts: the full method's threads would otherwise take both
#: cores (and the GIL) while the first map's colours are set.
HANDOVER_SECONDS = 1.0
#: Maps whose confidence is kept (an undo shows the earlier map's confidence colours at once).
KEEP_CONFIDENCE = 8
class CorrectionEvents(SignalGroup):
    """What a :class:`Correction` announces (on the owning thread)."""

    started = Signal(object)  # Job
    stage = Signal(object, str)  # Job, stage applied ("fast" or "full")
    finished = Signal(object)  # Job
    failed = Signal(object, str)  # Job, message
    cancelled = Signal(object)  # Job
    residuals = Signal()
    confidence = Signal()
    errors = Signal(object, object, object)  # Job, the map shown, its errors at every ground-truth row
    errors_dropped = Signal()  # the errors a re-match was to compute for the map shown will not come
    suggestions = Signal()
    status = Signal(str)


def default_settings():
    """The pipeline's defaults (fmap + IFM), as the pipeline panel starts."""
    from .run_settings import RunSettings

    return RunSettings("fmap", {}, "ifm", {}, "ifm")


class Correction(LandmarkSuggestions):
    """Re-match after landmark edits, residuals, confidence and suggestions for one :class:`SessionModel`."""

    def __init__(self, model: SessionModel, tasks: TaskRunner, dispatcher: Dispatcher, auto: bool = True):
        self.events = CorrectionEvents()
        self.model = model
        self.tasks = tasks
        self._post = dispatcher.post
        self.auto = bool(auto)
        #: Returns the pipeline settings a re-match uses (the pipeline panel's, in the window).
        self.settings_provider: Callable[[], Any] = default_settings
        #: Returns True when the confidence of every new map is wanted at once (confidence colours shown).
        self.wants_confidence: Callable[[], bool] = lambda: False
        self.job: Job | None = None
        self.last_job: Job | None = None
        self.memory = MapMemory(KEEP_CONFIDENCE)  # landmarks, residuals and confidence of each map seen
        self.confidence_task: int | None = None
        self._confidence_for: Any = None  # weakref to the map confidence_task computes the confidence of
        self._init_suggestions()
        self._session = None
        self._session_key: tuple | None = None
        self._worker_lock = threading.Lock()  # one PairSession user at a time
        model.undo_stack.applied.connect(self._on_history)
        model.events.pair.connect(self._on_pair)
        model.events.map.connect(self._on_map)
        tasks.events.finished.connect(self._on_task_finished)
        tasks.events.failed.connect(self._on_task_failed)
        tasks.events.cancelled.connect(self._on_task_cancelled)

    # --- keys -------------------------------------------------------------------------------------
    def landmark_key(self) -> tuple:
        """The current landmarks as ``((source_file, target_file), ...)``."""
        return tuple((lm.source, lm.target) for lm in self.model.landmarks)

    def landmarks_of_map(self, p2p: np.ndarray | None) -> tuple | None:
        """The landmark key ``p2p`` was computed for (None: no map, or one not seen)."""
        return self.memory.landmarks_of(p2p)

    def _set_residuals(self, p2p: np.ndarray, keys, residuals) -> None:
        if self.memory.set_residuals(p2p, keys, residuals):
            self.events.residuals.emit()

    @property
    def residuals(self) -> dict[tuple[int, int], float]:
        """``{(source_file, target_file): residual}`` of the shown map's landmarks (empty when unknown)."""
        return self.memory.residuals_of(self.model.p2p)

    @property
    def up_to_date(self) -> bool:
        """True when the shown map was computed for the current landmarks."""
        return self.landmarks_of_map(self.model.p2p) == self.landmark_key()

    @property
    def running(self) -> bool:
        """True while a re-match is running."""
        return self.job is not None

    # --- triggers ---------------------------------------------------------------------------------
    def set_auto(self, on: bool) -> None:
        """Re-match after each edit (on) or not; turning it on re-matches now if the map is out of date."""
        self.auto = bool(on)
        if not on:
            self.cancel()
        elif self.model.has_pair and self.model.landmarks and not self.up_to_date:
            self.rematch(trigger=None)

    def _on_history(self, kind: str) -> None:
        m = self.model
        if not m.has_pair:
            return
        key = self.landmark_key()
        if self.job is not None and self.job.key != key:
            self.cancel()
        # after an undo to a state without a map (before the first edit), nothing is re-matched
        wanted = kind in ("push", "redo") or (kind == "undo" and m.p2p is not None)
        if self.auto and wanted and not self.up_to_date and self.job is None:
            self.rematch()

    def _on_pair(self) -> None:
        self.cancel()
        self._session, self._session_key = None, None
        self.memory.clear()
        self._clear_suggestions()
        self.events.residuals.emit()
        self.events.confidence.emit()

    def _on_map(self) -> None:
        p2p = self.model.p2p
        if p2p is not None and self.landmarks_of_map(p2p) is None:
            self.memory.register(p2p, self.landmark_key())
        if self._suggest_for is not None and self._suggest_for() is not p2p:
            self._clear_suggestions()
        self.events.residuals.emit()  # the table shows the residuals of the map shown

    # --- re-matching --------------------------------------------------------------------------------
    def _session_for(self, settings, model_source, model_target):
        """The pair's :class:`~corrkit.rematch.PairSession` for ``settings`` (worker thread, under its lock: a
        cloud pair's first one finds its normals with the noise gate, 0.2-0.7 s)."""
        from corrkit.rematch import FAST_PARAMS, PairSession

        from .cloud_choice import rematch_shapes

        # a cloud's normals as the Run that showed the map kept them (one match per click, never two)
        source, target = rematch_shapes(model_source, model_target, settings.cloud_normals)
        key = (id(source), id(target), settings.initialiser, tuple(sorted(settings.init_params.items())),
               settings.refiner, tuple(sorted(settings.refine_params.items())))
        if self._session is None or self._session_key != key:
            sampled = bool(settings.refine_params.get("samples"))
            fast = None if sampled or settings.refiner not in ("ifm", "mwp") else FAST_PARAMS
            self._session = PairSession(source, target, settings.initialiser, settings.init_params,
                                        settings.refiner, settings.refine_params, fast_params=fast, threads=None)
            self._session_key = key
        return self._session

    def rematch(self, trigger: Any = "top") -> Job | None:
        """Re-run the pipeline for the current landmarks now (cancelling a running re-match).

        The maps attach to ``trigger`` in the undo history (default: the newest step; None: each
        map is a step of its own).
        """
        m = self.model
        if not m.has_pair:
            return None
        self.cancel()
        settings = self.settings_provider()
        session = partial(self._session_for, settings, m.source, m.target)  # made on the worker
        pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1) if m.landmarks else None
        job = Job(0, self.landmark_key(), pairs, m.undo_stack.top if trigger == "top" else trigger, settings)
        before = self.confidence_of(m.p2p)  # so the user is told whether the edit helped
        job.confidence_before = None if before is None else float(before.mean())
        job.fast_confidence = self.wants_confidence()
        # after a Run (or an undo) the map shown is not the session's last result; without it the
        # first click after a Run had no previous map to compete with the re-fit (flip13)
        job.shown = None if m.p2p is None else np.asarray(m.p2p)
        job.gt = m.gt  # the last map's error at every row, as a Run's final line reports it
        job.measured_on = m.source  # on the loaded source, as a Run's (and corrkit match's) errors
        job.task = self.tasks.start(partial(self._work, session, job, job.fast_confidence), "rematch")
        self.job = job
        self.events.started.emit(job)
        return job

    def cancel(self) -> None:
        """Stop the running re-match; the map shown stays (its results, if they still come, are dropped)."""
        job, self.job = self.job, None
        if job is not None:
            self.tasks.cancel(job.task)
            self.events.cancelled.emit(job)
            self._job_ended(job)

    def _job_ended(self, job: Job) -> None:
        if job.confidence_due is not None:  # the shown map's confidence will not come from its worker
            self._post(self._ask_confidence_again)
        if job.errors_due is not None:  # nor its errors: the colours compute them
            job.errors_due = None
            self._post(self.events.errors_dropped.emit)

    def _ask_confidence_again(self) -> None:
        if self.job is None and self.model.p2p is not None and self.confidence_of(self.model.p2p) is None:
            self.events.confidence.emit()  # the colours ask for it (request_confidence)

    def _work(self, session_for, job: Job, fast_confidence: bool, ctx) -> Job:
        """The re-match task (worker thread): prepare once, then each stage's map, residuals and confidence."""
        from corrkit.cancel import cancellable
        from corrkit.thread_warnings import thread_warnings

        from .spectral_worker import ensure_eigenbases

        while not self._worker_lock.acquire(timeout=0.05):  # a cancelled job may still finish its step
            ctx.check()
        try:
            # a new edit or Cancel stops the initial map (and its hypothesis search, which prepare() runs
            # too) at its next checkpoint (corrkit.cancel); the search's stages show as progress
            with cancellable(lambda: ctx.cancelled, lambda text, _f: ctx.report(f"Re-match: {text}…", -1.0)), \
                    thread_warnings() as caught:
                session = session_for()  # (its warnings are the job's too)
                if not session.prepared:
                    ctx.report("Re-match: eigenbases…", -1.0)
                    # in a child process, one solver per shape (see spectral_worker)
                    ensure_eigenbases((session.source, session.target), session.eigenpairs(), lambda: ctx.cancelled)
                    ctx.report("Re-match: descriptors and geodesic solvers (once per pair)…", -1.0)
                    session.prepare(confidence=False)  # the first map before the confidence's anchor rows
                stages = 2 if session.fast_values is not None else 1

                def on_step(stage: str, state) -> None:
                    total = max(int(state.info.get("total_steps") or 1), 1)
                    done = (0 if stage == "fast" or stages == 1 else 1) + min(state.step / total, 1.0)
                    name = "IFM* (first map)" if stage == "fast" else "full method"
                    ctx.report(f"Re-match: {name}, step {state.step}/{total}…", done / stages)

                ctx.report("Re-match: initial map…", 0.0)
                results = session.rematch(job.pairs, full=True, cancel=lambda: ctx.cancelled, on_step=on_step,
                                          shown=job.shown)
                for result in results:
                    last = result.stage == "full" or session.fast_values is None
                    job.applied.clear()
                    job.warnings = list(caught)  # (a copy: the worker may add to it while the stage shows)
                    job.errors_stage = result.stage if last and job.gt is not None else job.errors_stage
                    self._post(partial(self._apply_stage, job, result))
                    if last or fast_confidence:
                        if not session.confidence_prepared:
                            ctx.report("Re-match: confidence anchors (once per pair)…", -1.0)
                            session.prepare_confidence()
                        ctx.report("Re-match: confidence…", -1.0)  # (raises if a new edit cancelled the job)
                        conf = session.confidence(result)
                        self._post(partial(self._apply_confidence, job, result.p2p, conf))
                    if last and job.gt is not None:
                        from .geodesic import map_errors

                        ctx.report("Re-match: geodesic error…", -1.0)
                        errors = map_errors(job.measured_on, job.gt.source, job.gt.target, result.p2p,
                                            progress=lambda _f: ctx.check())
                        self._post(partial(self._apply_errors, job, result, errors))
                    if not last:  # let the GUI thread show the first map before the full method starts
                        deadline = time.monotonic() + HANDOVER_SECONDS
                        while not job.applied.is_set() and (left := deadline - time.monotonic()) > 0:
                            job.applied.wait(min(left, 0.02))
                            ctx.check()
            ctx.check()
            return job
        finally:
            self._worker_lock.release()

    def _mine(self, job: Job) -> bool:
        stack = self.model.undo_stack
        return (self.job is job and self.landmark_key() == job.key
                and (job.trigger is None or stack.is_applied(job.trigger)))

    def _apply_stage(self, job: Job, result) -> None:
        try:
            self._show_stage(job, result)
        finally:
            job.applied.set()

    def _show_stage(self, job: Job, result) -> None:
        if not self._mine(job):
            return  # superseded, cancelled or undone
        p2p = np.asarray(result.p2p, dtype=np.int64)
        name = "IFM*" if result.stage == "fast" else (job.settings.label or job.settings.refiner)
        text = job.trigger.text if job.trigger is not None else "the landmarks"
        self.memory.register(p2p, job.key)
        # the worker computes this map's confidence: the colours must not compute another one meanwhile
        due, errors_due = result.stage == "full" or job.fast_confidence, job.errors_stage == result.stage
        job.confidence_due, job.errors_due = SHOWING if due else None, SHOWING if errors_due else None
        self.model.commit_map(p2p, f"re-matched after “{text}” ({name})", attach=job.trigger is not None,
                              to=job.trigger)
        job.confidence_due = weakref.ref(self.model.p2p) if due else None
        job.errors_due = weakref.ref(self.model.p2p) if errors_due else None  # (colours wait: errors_due)
        self.memory.register(self.model.p2p, job.key)
        self._set_residuals(self.model.p2p, job.key, result.residuals)
        job.stages.append(result.stage)
        job.seconds[result.stage] = time.perf_counter() - job.started
        job.timings[result.stage] = dict(result.timings)
        self.events.stage.emit(job, result.stage)

    def _apply_errors(self, job: Job, result, errors: np.ndarray) -> None:
        due, job.errors_due, p2p = job.errors_due, None, self.model.p2p
        if self._mine(job) and job.stages[-1:] == [result.stage] and len(errors) and is_due_map(due, p2p):
            job.error[result.stage] = float(np.mean(errors))
            self.events.errors.emit(job, p2p, errors)
        elif due is not None:
            self.events.errors_dropped.emit()

    def errors_due(self, p2p: np.ndarray | None) -> bool:
        """True while the running re-match computes the errors of ``p2p`` (the colours wait for them)."""
        job = self.job
        due = job.errors_due if job is not None and self._mine(job) and job.gt is self.model.gt else None
        return due is SHOWING or is_due_map(due, p2p)

    # --- confidence --------------------------------------------------------------------------------
    def confidence_of(self, p2p: np.ndarray | None) -> np.ndarray | None:
        """The confidence ``(n,)`` of map ``p2p`` when it is known (None otherwise)."""
        return self.memory.confidence_of(p2p)

    def _apply_confidence(self, job: Job | None, p2p: np.ndarray, values: np.ndarray) -> None:
        m = self.model
        target = m.p2p
        # the map shown may be a copy made by commit_map: compare contents
        if target is None or (target is not p2p and not np.array_equal(target, p2p)):
            return
        if job is not None and job.key != self.landmark_key():
            return
        values = np.asarray(values, dtype=np.float64)
        self.memory.keep_confidence(target, values)  # (the last few: undo and redo bring their maps back)
        if job is not None and job.stages:  # posted after its stage's map: the map shown is that stage's
            job.confidence[job.stages[-1]] = float(values.mean())
            job.confidence_due = None
        self.events.confidence.emit()

    def provide_confidence(self, p2p: np.ndarray, values: np.ndarray) -> None:
        """The confidence of map ``p2p``, computed elsewhere (a pipeline run's worker). Given before the
        map is shown, the colours find it when it is (and compute no other)."""
        if p2p is self.model.p2p:
            self._apply_confidence(None, p2p, values)
        else:
            self.memory.keep_confidence(p2p, values)

    def request_confidence(self) -> int | None:
        """Compute the shown map's confidence on a worker unless known; returns the task id (None: known or no map)."""
        m = self.model
        p2p = m.p2p
        if p2p is None or self.confidence_of(p2p) is not None:
            return None
        job = self.job
        if job is not None and job.confidence_due is not None and self._mine(job):
            if job.confidence_due is SHOWING or job.confidence_due() is p2p:
                return None  # its re-match computes it (the values its result line quotes), 0.05 s after prepare
        if self._running_for(self.confidence_task, self._confidence_for, p2p):
            return self.confidence_task
        source, target = m.source, m.target
        pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1) if m.landmarks else None

        def run(ctx):
            from corrkit.confidence import map_confidence

            ctx.report("Confidence of the map…", -1.0)
            return p2p, map_confidence(source, target, p2p, None, pairs)

        self.confidence_task = self.tasks.start(run, "confidence")
        self._confidence_for = weakref.ref(p2p)
        return self.confidence_task

    # --- tasks ---------------------------------------------------------------------------------------
    def _running_for(self, task: int | None, made_for: Any, p2p: np.ndarray) -> bool:
        """Whether ``task`` is running for the map ``p2p`` (``made_for``: a weakref to its map). A task
        running for a map no longer shown is cancelled: its result would be dropped, and the shown
        map's would never come."""
        if task is None or not self.tasks.is_running(task):
            return False
        if made_for is not None and made_for() is p2p:
            return True
        self.tasks.cancel(task)
        return False

    def _on_task_finished(self, task_id: int, result) -> None:
        if self.job is not None and task_id == self.job.task:
            job, self.job = self.job, None
            self.last_job = job
            self.events.finished.emit(job)
            self._job_ended(job)
        elif task_id == self.confidence_task:
            self.confidence_task = None
            self._apply_confidence(None, *result)
        elif task_id == self.suggest_task:
            self.suggest_task = None
            self._suggestions_ready(*result)

    def _on_task_failed(self, task_id: int, message: str, details: str) -> None:
        if self.job is not None and task_id == self.job.task:
            job, self.job = self.job, None
            if details:
                import sys

                print(details, file=sys.stderr)
            self.events.failed.emit(job, message)
            self._job_ended(job)
        elif task_id == self.confidence_task:
            self.confidence_task = None
        elif task_id == self.suggest_task:
            self.suggest_task = None

    def _on_task_cancelled(self, task_id: int) -> None:
        if task_id == self.confidence_task:
            self.confidence_task = None
        elif task_id == self.suggest_task:
            self.suggest_task = None

    def residual(self, source_file: int, target_file: int) -> float | None:
        """The residual before pinning of the landmark pair (file indices) in the shown map's computation."""
        return self.residuals.get((int(source_file), int(target_file)))

    def note_run_residuals(self, p2p: np.ndarray, pairs_file: list[tuple[int, int]], residuals) -> None:
        """Residuals of map ``p2p`` from a run step; ``pairs_file``: its landmarks' file indices, in order."""
        self._set_residuals(p2p, pairs_file, residuals)
