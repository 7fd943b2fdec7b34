"""Explicit control of BLAS/OpenMP thread pools.

On 2-core machines, oversubscribed BLAS threads slow small matrix products (such as the
nearest-neighbour steps on a few hundred samples) by up to 8x, while the eigensolver gains from
all cores. Each stage therefore states how many threads it wants.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from contextvars import ContextVar
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    import numpy as np

# The most threads any corrkit stage may use in the current context (None: all cores).
_budget: ContextVar[int | None] = ContextVar("corrkit_thread_budget", default=None)

T = TypeVar("T")  # the result of the function :func:`in_background` runs


def available_cores() -> int:
    """Number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def thread_budget_size() -> int:
    """Threads corrkit may use here: the innermost :func:`thread_budget`, else all cores."""
    budget = _budget.get()
    return available_cores() if budget is None else budget


@contextlib.contextmanager
def thread_budget(count: int | None) -> Iterator[None]:
    """Cap every thread pool corrkit opens inside the block at ``count`` threads (None: all cores).

    This is what ``--threads`` sets: the eigensolver and large products, which otherwise use all
    cores, stay within it too. Budgets nest; an inner one cannot exceed the outer one.
    """
    outer = thread_budget_size()
    token = _budget.set(outer if count is None else max(1, min(int(count), outer)))
    try:
        with blas_threads(None):
            yield
    finally:
        _budget.reset(token)


def set_thread_budget(count: int | None) -> None:
    """Set the budget for the rest of the current context (scripts; libraries use :func:`thread_budget`)."""
    _budget.set(None if count is None else max(1, int(count)))
    _pools().limit(limits=thread_budget_size())


_controller = None


def _pools():
    """One ThreadpoolController for the process: finding the loaded libraries costs ~0.6 ms a call."""
    global _controller
    if _controller is None:
        import scipy.linalg  # noqa: F401 - load scipy's BLAS first, so the controller sees it
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


@contextlib.contextmanager
def blas_threads(count: int | None) -> Iterator[None]:
    """Limit BLAS and OpenMP pools to ``count`` threads inside the block (None: the whole budget).

    The limit never exceeds the current :func:`thread_budget`.
    """
    budget = thread_budget_size()
    limit = budget if count is None else max(1, min(int(count), budget))
    with _pools().limit(limits=limit):
        yield


def threads_for_product(rows: int, cols: int, inner: int) -> int:
    """Threads worth using for a dense product of the given size: one below 1e7 multiply-adds, else the budget.

    Measured on a 2-core machine with nothing else running: two OpenBLAS threads halve a
    5000x100 by 100x100 product (5e7 multiply-adds, 5.5 -> 2.7 ms in float64) and still gain 1.3x
    at 1e7. Under contention from another process two threads can be far slower (a 10000x30 by
    30x10000 product ran 25x slower), which is what the budget (``--threads``, one thread per
    benchmark worker) is for.
    """
    return 1 if rows * cols * inner < 1e7 else thread_budget_size()


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` on :func:`threads_for_product` threads (2-D operands)."""
    with blas_threads(threads_for_product(a.shape[0], b.shape[1], a.shape[1])):
        return a @ b


_executor = None


def in_row_blocks(rows: int, work: Callable[[int, int], object], threads: int, min_rows: int = 256) -> None:
    """Run ``work(start, stop)`` over ``[0, rows)``: in ``threads`` contiguous blocks on Python threads.

    For numpy kernels that release the GIL (products, gathers, partitions): one block per thread,
    each with single-threaded BLAS, which also overlaps the non-BLAS parts (measured at 5k x 32
    candidates: 1.4x on two cores). ``threads`` is capped by the budget and by ``rows / min_rows``;
    with one thread ``work(0, rows)`` runs here, with BLAS limited to one thread as well.
    """
    global _executor
    import threading

    count = max(1, min(int(threads), thread_budget_size(), rows // max(1, int(min_rows))))
    if threading.current_thread().name.startswith("corrkit-rows"):
        count = 1  # already inside a block: never wait on the pool from one of its own threads
    with blas_threads(1):
        if count == 1:
            work(0, rows)
            return
        if _executor is None or _executor._max_workers < count:
            from concurrent.futures import ThreadPoolExecutor

            _executor = ThreadPoolExecutor(max_workers=max(count, available_cores()),
                                           thread_name_prefix="corrkit-rows")
        from .thread_warnings import held_warnings, reissue

        bounds = [rows * i // count for i in range(count + 1)]
        calls = [held_warnings(work, a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        futures = [_executor.submit(call) for call, _held in calls]
        try:
            for future in futures:
                future.result()
        finally:  # the blocks' warnings, shown on this thread (its thread_warnings block takes them)
            for future in futures:
                future.exception()  # (waits for every block: none is still adding to its list)
            for _call, held in calls:
                reissue(held)


_background = None


class WarningsAtResult(Future):
    """A future whose ``result()`` first shows, on the thread calling it, the warnings its work held back."""

    def __init__(self) -> None:
        super().__init__()
        self.held: list = []  # (corrkit.thread_warnings.held_warnings)

    def result(self, timeout: float | None = None) -> Any:
        try:
            return super().result(timeout)
        finally:
            if self.done():
                from .thread_warnings import reissue

                reissue(self.held)  # (empties the list: a second result() shows nothing again)


def in_background(fn: Callable[..., T], *args: Any) -> Future[T]:
    """``fn(*args)`` on a background thread when the budget has a second thread, else right here.

    Returns a :class:`concurrent.futures.Future`. For setup work that releases the GIL (sparse
    factorisations, kd-tree queries) and overlaps the caller's own work on the other core. The warnings
    ``fn`` raises are held back and shown on the thread that first calls ``result()`` (so that thread's
    :func:`corrkit.thread_warnings.thread_warnings` block takes them); a result never asked for drops them.
    """
    from concurrent.futures import ThreadPoolExecutor

    global _background
    import threading

    nested = threading.current_thread().name.startswith("corrkit-background")  # never wait on itself
    if thread_budget_size() > 1 and not nested:
        if _background is None:
            _background = ThreadPoolExecutor(max_workers=1, thread_name_prefix="corrkit-background")
        from .thread_warnings import held_warnings

        done = WarningsAtResult()
        call, done.held = held_warnings(fn, *args)
        _background.submit(_settle, done, call)
        return done
    done = WarningsAtResult()  # here: its warnings are shown on this thread as they come (none held)
    _settle(done, lambda: fn(*args))
    return done


def _settle(done: Future, call: Callable[[], Any]) -> None:
    """Run ``call`` for ``done`` and settle it with the result or the exception (nothing if cancelled)."""
    if not done.set_running_or_notify_cancel():  # cancelled while queued: never run (as the pool's own futures)
        return
    try:
        done.set_result(call())
    except BaseException as exc:  # noqa: BLE001 - delivered by result(), as from a thread
        done.set_exception(exc)
