"""Work off the UI thread: loading, spectral precomputation, error maps.

A :class:`TaskRunner` lives on the GUI thread and runs plain Python callables on daemon threads.
Results come back through queued Qt signals tagged with the task id, so a cancelled or superseded
task's late result is simply dropped. Cancelling is cooperative (the callable checks
:meth:`TaskContext.check` between steps); a long library call that cannot be interrupted keeps its
thread busy until it returns, but the UI forgets it immediately, and daemon threads never block
the program from exiting.
"""

from __future__ import annotations

import threading
import traceback
import warnings
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QObject, Signal

from corrkit.errors import CancelledError, CorrkitError


class TaskContext:
    """Handed to a task: report progress and check for cancellation."""

    def __init__(self, runner: TaskRunner, task_id: int):
        self._runner, self.task_id = runner, task_id
        self._cancel = threading.Event()
        self.warnings: list[str] = []

    @property
    def cancelled(self) -> bool:
        """True once the user asked to cancel."""
        return self._cancel.is_set()

    def check(self) -> None:
        """Raise :class:`CancelledError` if cancelled."""
        if self._cancel.is_set():
            raise CancelledError()

    def report(self, text: str, fraction: float = -1.0) -> None:
        """Show ``text`` and a fraction done in [0, 1] (negative: unknown); also checks cancel."""
        self.check()
        self._runner.progress.emit(self.task_id, text, float(fraction))


class TaskRunner(QObject):
    """Starts tasks on daemon threads and relays progress, results and failures as signals."""

    progress = Signal(int, str, float)
    finished = Signal(int, object)
    failed = Signal(int, str, str)
    cancelled = Signal(int)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._next = 1
        self._running: dict[int, TaskContext] = {}
        self.finished.connect(self._forget)
        self.failed.connect(lambda i, *_: self._forget(i))
        self.cancelled.connect(self._forget)

    def _forget(self, task_id: int, *_: Any) -> None:
        self._running.pop(task_id, None)

    def start(self, fn: Callable[[TaskContext], Any], name: str = "task", capture_warnings: bool = False) -> int:
        """Run ``fn(ctx)`` on a daemon thread; returns the task id used in the signals.

        With ``capture_warnings``, warnings raised by ``fn`` are collected as text in
        ``ctx.warnings`` (``warnings.catch_warnings`` is process-global, so only one task at a time
        should ask for this: the loader).
        A :class:`CorrkitError` fails with its own message; any other exception fails with its text
        and traceback (the app never dies of it).
        """
        task_id = self._next
        self._next += 1
        ctx = TaskContext(self, task_id)
        self._running[task_id] = ctx

        def run():
            try:
                if capture_warnings:
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always")
                        result = fn(ctx)
                    ctx.warnings.extend(str(w.message) for w in caught)
                else:
                    result = fn(ctx)
                if ctx.cancelled:
                    self.cancelled.emit(task_id)
                else:
                    self.finished.emit(task_id, result)
            except CancelledError:
                self.cancelled.emit(task_id)
            except CorrkitError as exc:
                self.failed.emit(task_id, str(exc), "")
            except Exception as exc:  # noqa: BLE001 - report every failure, never crash the UI
                self.failed.emit(task_id, f"{type(exc).__name__}: {exc}", traceback.format_exc())

        threading.Thread(target=run, name=f"corrkit-{name}-{task_id}", daemon=True).start()
        return task_id

    def cancel(self, task_id: int | None) -> None:
        """Ask a task to stop; its result, if it still arrives, is reported as cancelled."""
        ctx = self._running.get(task_id) if task_id is not None else None
        if ctx is not None:
            ctx._cancel.set()

    def is_running(self, task_id: int | None) -> bool:
        """True while the task has neither finished, failed nor been cancelled."""
        return task_id in self._running

    def cancel_all(self) -> None:
        """Cancel every running task."""
        for ctx in list(self._running.values()):
            ctx._cancel.set()

    @property
    def busy(self) -> bool:
        """True while any task runs."""
        return bool(self._running)
