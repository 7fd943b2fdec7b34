"""Getting results from worker threads back to the thread that owns the model (plain Python).

The model's objects (:class:`~.tasks.TaskRunner`, :class:`~.run_controller.RunController`) run
numerics on worker threads and never touch model state there: they hand a callable to a
*dispatcher*, whose ``post(fn)`` runs ``fn`` later on the owning thread. The Qt program uses
:class:`corrkit_app.qt_bridge.QtDispatcher` (a queued signal into the GUI event loop); tests and
scripts without Qt use :class:`CallQueue` and drain it themselves.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from typing import Protocol


class Dispatcher(Protocol):
    """Runs callables on the thread that owns the model."""

    def post(self, fn: Callable[[], object]) -> None:
        """Queue ``fn`` to run on the owning thread (safe to call from any thread)."""


class CallQueue:
    """A dispatcher without an event loop: :meth:`process` runs what workers posted."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Callable[[], object]] = queue.SimpleQueue()

    def post(self, fn: Callable[[], object]) -> None:
        """Queue ``fn`` (any thread)."""
        self._queue.put(fn)

    def process(self, timeout: float = 0.0) -> int:
        """Run every queued callable, waiting up to ``timeout`` s for the first; returns how many ran."""
        ran = 0
        try:
            fn = self._queue.get(timeout=timeout) if timeout > 0 else self._queue.get_nowait()
        except queue.Empty:
            return 0
        while True:
            fn()
            ran += 1
            try:
                fn = self._queue.get_nowait()
            except queue.Empty:
                return ran

    def wait_until(self, condition: Callable[[], bool], timeout: float = 30.0) -> bool:
        """Process posted calls until ``condition()`` holds; False on timeout."""
        deadline = time.monotonic() + timeout
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.process(timeout=min(left, 0.05))
        return True
