"""Explicit control of BLAS/OpenMP thread pools.

On 2-core machines, oversubscribed BLAS threads slow small matrix products (such as the
nearest-neighbour steps on a few hundred samples) by up to 8x, while the eigensolver gains from
all cores. Each stage therefore states how many threads it wants.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from contextvars import ContextVar

# The most threads any corrkit stage may use in the current context (None: all cores).
_budget: ContextVar[int | None] = ContextVar("corrkit_thread_budget", default=None)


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
    from threadpoolctl import threadpool_limits

    _budget.set(None if count is None else max(1, int(count)))
    threadpool_limits(limits=thread_budget_size())


@contextlib.contextmanager
def blas_threads(count: int | None) -> Iterator[None]:
    """Limit BLAS and OpenMP pools to ``count`` threads inside the block (None: the whole budget).

    The limit never exceeds the current :func:`thread_budget`.
    """
    from threadpoolctl import threadpool_limits

    budget = thread_budget_size()
    limit = budget if count is None else max(1, min(int(count), budget))
    with threadpool_limits(limits=limit):
        yield


def threads_for_product(rows: int, cols: int, inner: int) -> int:
    """Threads worth using for a dense product of the given size.

    One thread below ~1 GFLOP: measured here, a 10000x30 by 30x10000-sized product ran 25x slower
    on 2 OpenBLAS threads than on one while another process kept the cores busy.
    """
    return 1 if rows * cols * inner < 5e8 else thread_budget_size()
