"""Work off the UI thread: loading, spectral precomputation, error maps (plain Python, no Qt).

A :class:`TaskRunner` belongs to the thread that owns the model and runs plain Python callables on
daemon threads. Progress, results and failures come back through its dispatcher (see
:mod:`.dispatch`) as psygnal events tagged with the task id, so a cancelled or superseded task's
late result is simply dropped. Cancelling is cooperative (the callable checks
:meth:`TaskContext.check` between steps); a long library call that cannot be interrupted keeps its
thread busy until it returns, but the UI forgets it immediately, and daemon threads never block
the program from exiting.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from typing import Any

from psygnal import Signal, SignalGroup

from corrkit.errors import CancelledError, CorrkitError
from corrkit.thread_warnings import thread_warnings

from .dispatch import Dispatcher


class TaskContext:
    """Handed to a task: report progress and check for cancellation."""

    def __init__(self, runner: TaskRunner, task_id: int):
        self._runner, self.task_id = runner, task_id
        self._cancel = threading.Event()
        self.warnings: list[str] = []
        self.background = False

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
        self._runner.report(self.task_id, text, float(fraction))

    def request_cancel(self) -> None:
        """Ask the task to stop (any thread)."""
        self._cancel.set()


class TaskEvents(SignalGroup):
    """Task outcomes, emitted on the owning thread."""

    progress = Signal(int, str, float)
    finished = Signal(int, object)
    failed = Signal(int, str, str)
    cancelled = Signal(int)


class TaskRunner:
    """Starts tasks on daemon threads and relays progress, results and failures as :attr:`events`."""

    def __init__(self, dispatcher: Dispatcher):
        self.events = TaskEvents()
        self._post = dispatcher.post
        self._next = 1
        self._running: dict[int, TaskContext] = {}
        self._threads: list[threading.Thread] = []  # started and maybe still alive (join_all)

    def report(self, task_id: int, text: str, fraction: float) -> None:
        """Relay a progress report (any thread)."""
        self._post(lambda: self.events.progress.emit(task_id, text, fraction))

    def _end(self, task_id: int, outcome: str, *args: Any) -> None:
        # on the owning thread: forget the task, then announce how it ended
        def deliver():
            self._running.pop(task_id, None)
            getattr(self.events, outcome).emit(task_id, *args)

        self._post(deliver)

    def start(self, fn: Callable[[TaskContext], Any], name: str = "task", capture_warnings: bool = False,
              background: bool = False) -> int:
        """Run ``fn(ctx)`` on a daemon thread; returns the task id used in the events.

        A ``background`` task (a quick read-out) shows no progress and is not cancelled by
        :meth:`cancel_foreground` (the Cancel button).

        With ``capture_warnings``, the warnings raised by ``fn`` on its thread are collected as text in
        ``ctx.warnings`` (:func:`corrkit.thread_warnings.thread_warnings`: another thread's stay its own).
        A :class:`CorrkitError` fails with its own message; any other exception fails with its text
        and traceback (the app never dies of it).
        """
        task_id = self._next
        self._next += 1
        ctx = TaskContext(self, task_id)
        ctx.background = background
        self._running[task_id] = ctx

        def run():
            try:
                if capture_warnings:
                    with thread_warnings() as caught:
                        result = fn(ctx)
                    ctx.warnings.extend(caught)
                else:
                    result = fn(ctx)
                if ctx.cancelled:
                    self._end(task_id, "cancelled")
                else:
                    self._end(task_id, "finished", result)
            except CancelledError:
                self._end(task_id, "cancelled")
            except Exception as exc:  # noqa: BLE001 - report every failure, never crash the UI
                if ctx.cancelled:  # asked to stop: how it stopped does not matter
                    self._end(task_id, "cancelled")
                elif isinstance(exc, CorrkitError):
                    self._end(task_id, "failed", str(exc), "")
                else:
                    self._end(task_id, "failed", f"{type(exc).__name__}: {exc}", traceback.format_exc())

        thread = threading.Thread(target=run, name=f"corrkit-{name}-{task_id}", daemon=True)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()
        return task_id

    def join_all(self, timeout: float, name: str | None = None) -> bool:
        """Wait up to ``timeout`` seconds in all for the task threads (``name``: that ``start`` name's
        only) to end; True if none is left.

        For closing: a worker still running when the interpreter exits (a re-match's confidence
        at 50k takes seconds) posts into a Qt that is being torn down, which left an exception
        set that the exit reported (``TypeError: an integer is required`` on stdout, status 120).
        Cancel first (:meth:`cancel_all`): a cancelled task stops at its next check.
        """
        import time

        deadline = time.monotonic() + max(float(timeout), 0.0)
        waited = [t for t in self._threads if name is None or t.name.startswith(f"corrkit-{name}-")]
        for thread in waited:
            thread.join(max(deadline - time.monotonic(), 0.0))
        self._threads = [t for t in self._threads if t.is_alive()]
        return not any(t.is_alive() for t in waited)

    def cancel(self, task_id: int | None) -> None:
        """Ask a task to stop; its result, if it still arrives, is reported as cancelled."""
        ctx = self._running.get(task_id) if task_id is not None else None
        if ctx is not None:
            ctx.request_cancel()

    def is_running(self, task_id: int | None) -> bool:
        """True while the task has neither finished, failed nor been cancelled."""
        return task_id in self._running

    def shows_progress(self, task_id: int) -> bool:
        """True for a running, not cancelled task whose progress the user should see."""
        ctx = self._running.get(task_id)
        return ctx is not None and not ctx.background and not ctx.cancelled

    @property
    def foreground_busy(self) -> bool:
        """True while a task that shows progress runs (a cancelled one is forgotten at once)."""
        return any(not ctx.background and not ctx.cancelled for ctx in self._running.values())

    def cancel_all(self) -> None:
        """Cancel every running task."""
        for ctx in list(self._running.values()):
            ctx.request_cancel()

    @property
    def busy(self) -> bool:
        """True while any task that was not cancelled runs."""
        return any(not ctx.cancelled for ctx in self._running.values())
