"""Cooperative cancel and stage progress for long core computations (no Qt, no threads of its own).

The initial map's hypothesis search (:mod:`corrkit.hypotheses`: 33 fits, coarse ZoomOut, the twist
and the confidence check's IFM* probes) runs for about a second at 5k vertices and for many
seconds at 50k, inside one call of the initialiser. A caller that may want to stop it (the app's
worker thread, a re-match) wraps the call in :func:`cancellable`; the search calls
:func:`checkpoint` between its candidates and stages, which raises
:class:`corrkit.errors.CancelledError` once the caller's ``cancelled()`` returns True and tells
the caller's ``progress`` which stage starts. Without a :func:`cancellable` block a checkpoint does
nothing (the CLI stops by Ctrl-C, which Python delivers anywhere). Example::

    stop = threading.Event()
    with cancellable(stop, progress=lambda text, fraction: print(text)):
        init = initial_map(source, target)         # raises CancelledError soon after stop.set()

The hook is a :class:`contextvars.ContextVar`, so it holds for the thread (or context) that set it
only; blocks nest, and an inner block stops when either its own or an outer ``cancelled`` says so.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field

from .errors import CancelledError


@dataclass(frozen=True)
class _Hook:
    cancelled: Callable[[], bool] | None
    progress: Callable[[str, float], None] | None
    outer: _Hook | None
    stage: list[str] = field(default_factory=list)  # the last named stage, for the error message

    def stage_name(self) -> str | None:
        hook: _Hook | None = self
        while hook is not None and not hook.stage:
            hook = hook.outer
        return hook.stage[-1] if hook is not None else None

    def stop_requested(self) -> bool:
        hook: _Hook | None = self
        while hook is not None:
            if hook.cancelled is not None and hook.cancelled():
                return True
            hook = hook.outer
        return False


_HOOK: ContextVar[_Hook | None] = ContextVar("corrkit_cancel_hook", default=None)


@contextmanager
def cancellable(cancelled: Callable[[], bool] | threading.Event | None = None,
                progress: Callable[[str, float], None] | None = None) -> Iterator[None]:
    """Within this block (this thread/context only), :func:`checkpoint` may stop the work and report stages.

    ``cancelled``: a callable returning True once the work should stop, or a
    :class:`threading.Event` (set = stop). ``progress(text, fraction)``: called at each named
    checkpoint with the stage's description and a fraction done in [0, 1] (negative: unknown);
    it may itself raise :class:`~corrkit.errors.CancelledError` (the app's task context does).
    """
    check = cancelled.is_set if isinstance(cancelled, threading.Event) else cancelled
    token = _HOOK.set(_Hook(check, progress, _HOOK.get()))
    try:
        yield
    finally:
        _HOOK.reset(token)


def checkpoint(stage: str | None = None, fraction: float = -1.0) -> None:
    """Raise :class:`~corrkit.errors.CancelledError` if the enclosing :func:`cancellable` asks to stop.

    ``stage`` (a short description of the work that starts now, e.g. ``"hypothesis search:
    coarse refinement"``) and ``fraction`` go to that block's ``progress``; a checkpoint without
    ``stage`` only checks. Costs a context-variable lookup when no block is active.
    """
    hook = _HOOK.get()
    if hook is None:
        return
    if hook.stop_requested():
        where = stage or hook.stage_name()
        raise CancelledError(f"cancelled by the user{f' during {where}' if where else ''}")
    if stage is not None:
        hook.stage[:] = [stage]
        h: _Hook | None = hook
        while h is not None and h.progress is None:  # the innermost block that shows progress
            h = h.outer
        if h is not None:
            h.progress(stage, float(fraction))
