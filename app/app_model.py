"""The whole app as a plain-Python model, the counterpart of napari's ``ViewerModel``.

:class:`AppModel` holds what a window shows and edits, with no Qt in it:

- :attr:`session` (:class:`~.model.SessionModel`): shapes, map, ground truth, landmarks, undo;
- :attr:`tasks` (:class:`~.tasks.TaskRunner`): work on daemon threads;
- :attr:`loader` (:class:`~.loading.Loader`): pairs and their files;
- :attr:`colouring` (:class:`~.coloring.Colouring`): colour mode, colours, error values, legend;
- :attr:`interaction` (:class:`~.interaction.Interaction`): explore / add / move by clicks;
- :attr:`runs` (:class:`~.run_controller.RunController`): the matching pipeline step by step;
- :attr:`correction` (:class:`~.correction.Correction`): re-matching after each landmark edit,
  landmark residuals, the map's confidence and suggested landmarks.

Results from worker threads reach the model through ``dispatcher.post`` (a queued Qt signal in
the program, :class:`~.dispatch.CallQueue` in tests and scripts), so every event fires on the
thread that owns the model. The Qt window (:mod:`.main_window`) and the workbench
(:mod:`.workbench`) observe these objects' ``events`` and call their methods.
"""

from __future__ import annotations

from .coloring import Colouring
from .correction import Correction
from .dispatch import Dispatcher
from .interaction import Interaction
from .loading import DEFAULT_EIGEN_K, Loader
from .model import SessionModel
from .run_controller import RunController
from .run_settings import StepResult
from .tasks import TaskRunner

#: Seconds the app waits at close for cancelled tasks to stop (a task in a long library call may
#: take longer; it is then left running, as a daemon thread).
SHUTDOWN_WAIT = 3.0
#: Seconds the app waits at close for an export being written (it does not stop at a cancel, and
#: Export > Everything takes seconds: a close would leave the user's folder with part of the files).
EXPORT_CLOSE_WAIT = 60.0


class AppModel:
    """Session, loading, colours, clicks and runs of one window, composed (see the module docstring)."""

    def __init__(self, dispatcher: Dispatcher, eigen_k: int = DEFAULT_EIGEN_K, auto_rematch: bool = True):
        self.dispatcher = dispatcher
        self.session = SessionModel()
        self.tasks = TaskRunner(dispatcher)
        self.loader = Loader(self.session, self.tasks, eigen_k)
        self.colouring = Colouring(self.session, self.tasks)
        self.interaction = Interaction(self.session, self.tasks)
        self.runs = RunController(self.session, dispatcher)
        self.correction = Correction(self.session, self.tasks, dispatcher, auto=auto_rematch)
        c = self.correction
        self.colouring.confidence_of = c.confidence_of
        self.colouring.request_confidence = c.request_confidence
        c.wants_confidence = lambda: self.colouring.mode == "confidence"
        c.events.confidence.connect(self.colouring.refresh)
        # one error computation per map: the re-match's errors colour its map (the colours wait for them)
        self.colouring.errors_due = c.errors_due
        c.events.errors.connect(self._on_rematch_errors)
        c.events.errors_dropped.connect(self.colouring.refresh)
        c.events.started.connect(lambda _job: self.runs.cancel())  # a run's map would miss the new landmarks
        self.loader.events.loaded.connect(self._on_loaded)
        self.runs.events.step_computed.connect(self._on_step_computed)
        self.runs.events.step_applied.connect(self._on_step_applied)

    def _on_loaded(self, result) -> None:
        # after the views took the new shapes (Loader.events.shapes): colours can be shown
        self.colouring.set_source_colors(result.source_colors)

    def _on_rematch_errors(self, job, p2p, errors) -> None:
        if job.gt is not self.session.gt:  # ground truth loaded meanwhile: these rows are another's
            self.colouring.refresh()
            return
        self.colouring.provide_errors(p2p, errors)
        if self.colouring.mode == "error":
            self.colouring.refresh()

    def _on_step_computed(self, res: StepResult) -> None:
        # the worker's errors and confidence colour the step's map at once (no task of their own per step)
        if res.p2p is not None and res.errors is not None and res.errors_exact:
            self.colouring.provide_errors(res.p2p, res.errors)
        if res.p2p is not None and res.confidence is not None:
            self.correction.provide_confidence(res.p2p, res.confidence)

    def _on_step_applied(self, res: StepResult) -> None:
        # the worker's landmark residuals of the step's map (the table); its confidence came with the map
        m, run = self.session, self.runs.active
        if res.p2p is None or m.p2p is not res.p2p:
            return
        residuals = res.state.info.get("landmark_residuals")
        if residuals is not None and run is not None and run.landmarks is not None:
            keys = [(m.file_index(0, s), m.file_index(1, t)) for s, t in run.landmarks]
            self.correction.note_run_residuals(res.p2p, keys, residuals)

    @property
    def busy(self) -> bool:
        """True while any task (load, precomputation, errors, a pick read-out) has not been applied."""
        return self.tasks.busy

    def cancel_work(self) -> None:
        """Cancel loading, precomputation and error colours; the session stays as it was."""
        self.loader.cancel()
        self.colouring.cancel()
        self.correction.cancel()

    def shutdown(self) -> None:
        """Stop runs and tasks (the window is closing), waiting up to :data:`SHUTDOWN_WAIT` s for them, after
        up to :data:`EXPORT_CLOSE_WAIT` s for an export being written to finish."""
        self.runs.shutdown()
        self.correction.cancel()
        self.tasks.join_all(EXPORT_CLOSE_WAIT, name="export")  # (app/export_task.py) the files the user asked for
        self.tasks.cancel_all()
        self.tasks.join_all(SHUTDOWN_WAIT)
