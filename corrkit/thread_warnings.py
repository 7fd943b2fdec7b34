"""Warnings raised on one thread, collected for that thread's caller instead of going to stderr.

``warnings.catch_warnings`` is process-global: a block recording on one thread takes every other
thread's warnings too (round 14: an app load's list got a concurrent re-match's; a Dask worker running
two pair tasks on its threads can swap their notes or lose them when one block ends). So corrkit
collects warnings only here: :func:`thread_warnings` routes the warnings shown on *its own thread* into
a list and leaves every other thread's as they were. The batch tasks (:mod:`corrkit.batch_tasks`) and
the app (its loader, landmark loads, re-match, runs, exports) use it; a block may also take only some
categories and drop them (:meth:`corrkit.datasets.CorrespondenceDataset.load`'s mesh notes).

The router replaces ``warnings._showwarnmsg`` (the hook every shown warning passes through, which the
module invites replacing), not ``warnings.showwarning``: a ``catch_warnings(record=True)`` block on
another thread swaps ``showwarning`` for the default while it lasts and restores, on exit, the one it
found on entry, so a router there took this thread's warnings into that block's list and was lost
when a block begun before it ended. ``catch_warnings`` leaves ``_showwarnmsg`` alone.

Only a warning that the filters let through is shown, and Python shows a warning once per place by
default: the Run (or an earlier load, or the previous pair on this worker) may have shown it already.
Every use therefore makes sure every warning of corrkit's own categories (notes about a file: a mesh,
landmarks, picked points, parameters, a session) is shown (``always``; a ``catch_warnings`` block
elsewhere, a test's, may have dropped that filter on exit), unless the caller chose ``ignore`` or
``error`` for that category itself. ``every_time=True`` (the batch tasks, which report every warning
of each pair) also shows every other warning each time while such a block is open anywhere, as the
``simplefilter("always")`` of their former record blocks did; the last block to close takes that
filter away again.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_Sink = tuple[list[str], tuple[type[Warning], ...]]
_sinks: dict[int, list[_Sink]] = {}  # thread id -> its open blocks, innermost last
_lock = threading.Lock()
_next_show: Callable[[Any], None] | None = None  # the hook the router found (unrouted warnings go there)
_EVERY_TIME = ("always", None, Warning, None, 0)  # the filter of the every_time blocks
_every_time_blocks = 0
_every_time_ours = False  # the filter was put there by the first block (not the caller's own)


def _route(msg: Any) -> None:
    for sink, categories in reversed(_sinks.get(threading.get_ident(), ())):
        if issubclass(msg.category, categories):
            text = str(msg.message)
            if text not in sink:
                sink.append(text)
            return
    (_next_show or warnings._showwarnmsg_impl)(msg)


def _shown_always() -> tuple[type[Warning], ...]:
    from .errors import ShapeWarning
    from .landmarks import LandmarkWarning
    from .pickpoints import SnapWarning
    from .plugin_spec import ParameterWarning
    from .session import SessionWarning

    return ShapeWarning, LandmarkWarning, SnapWarning, ParameterWarning, SessionWarning


def _install() -> None:
    global _next_show
    with _lock:
        if warnings._showwarnmsg is not _route:
            _next_show = warnings._showwarnmsg
            warnings._showwarnmsg = _route
        for category in _shown_always():
            if _own_choice(category) is None:
                warnings.filterwarnings("always", category=category)


def _own_choice(category: type[Warning]) -> str | None:
    """The action of the first filter of ``warnings.filters`` naming ``category`` or another corrkit category
    it derives from, for every message and module, if it is ``always`` (ours, or the caller's) or the
    caller's ``ignore`` / ``error`` (a script's ``filterwarnings('ignore', category=ShapeWarning)``:
    respected, not overridden); else None. Blanket filters (``PYTHONWARNINGS=ignore``: category
    ``Warning``) do not count: the app's banners need corrkit's notes under them too."""
    for action, message, cat, module, lineno in warnings.filters:
        if (message is None and module is None and not lineno and issubclass(category, cat)
                and getattr(cat, "__module__", "").startswith("corrkit")):
            return action if action in ("always", "ignore", "error") else None
    return None


def _every_time(on: bool) -> None:
    """Count the open ``every_time`` blocks; the first puts :data:`_EVERY_TIME` first, the last removes it."""
    global _every_time_blocks, _every_time_ours
    with _lock:
        _every_time_blocks += 1 if on else -1
        if on and warnings.filters[:1] != [_EVERY_TIME]:
            if _EVERY_TIME in warnings.filters:  # (the caller's, further down: moved first, as simplefilter does)
                warnings.filters.remove(_EVERY_TIME)
            else:
                _every_time_ours = True
            warnings.filters.insert(0, _EVERY_TIME)
        elif not on and _every_time_blocks == 0 and _every_time_ours:
            _every_time_ours = False
            if _EVERY_TIME in warnings.filters:
                warnings.filters.remove(_EVERY_TIME)
        else:
            return
        warnings._filters_mutated()  # the once-per-place registries are out of date


@contextmanager
def thread_warnings(categories: tuple[type[Warning], ...] | type[Warning] = Warning,
                    every_time: bool = False) -> Iterator[list[str]]:
    """Collect the texts of the warnings of ``categories`` raised on this thread inside the block (each
    once, in order); other threads' warnings, and this thread's of other categories, go where they went.

    A block inside another on the same thread takes the inner warnings of its categories alone; the
    outer one goes on collecting after it. ``every_time``: every warning is shown each time it is raised
    (not once per place) while the block is open (see the module docstring)."""
    _install()
    if every_time:
        _every_time(True)
    sink: list[str] = []
    entry: _Sink = (sink, categories if isinstance(categories, tuple) else (categories,))
    key = threading.get_ident()
    _sinks.setdefault(key, []).append(entry)
    try:
        yield sink
    finally:
        stack = _sinks.get(key, [])
        for i in range(len(stack) - 1, -1, -1):  # by identity: two empty sinks are equal lists
            if stack[i] is entry:
                del stack[i]
                break
        if not stack:
            _sinks.pop(key, None)
        if every_time:
            _every_time(False)
