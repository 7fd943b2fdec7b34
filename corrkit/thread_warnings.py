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
``simplefilter("always")`` of their former record blocks did.

That filter is installed once and never removed: its message pattern matches every text while an
every_time block is open and none otherwise. Until round 17 the blocks inserted a plain ``always`` filter
and the last one removed it, and ``catch_warnings`` (which puts back on exit the filters of its entry)
on another thread undid either step: the filter was left behind for the whole process, or it vanished
under an open block, whose next pair then lost a note shared with the previous one. Now a left-behind
filter is inert, and each block's entry puts it first again if it is missing. One overlap remains: a
``catch_warnings`` block that was open when the filter was *first* installed, and ends while an
every_time block is open, takes it away until the next block's entry.

Code on corrkit's helper threads (:func:`corrkit.threads.in_background`, :func:`corrkit.threads.in_row_blocks`)
runs under :func:`held_warnings`: its warnings are held back and shown on the caller's thread when the
caller takes the result, so the caller's block collects them.

A ``catch_warnings(record=True)`` (``pytest.warns``, a library's own record block) *inside* a block on the
same thread records nothing of the block's categories: the block takes them first. A record block cannot
be told apart by thread, so this is by design; put the record block outside, or read the block's list.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

T = TypeVar("T")  # the result of a held call

_Sink = tuple[list[Any], tuple[type[Warning], ...], bool]  # (texts or messages, categories, keeps messages)
_sinks: dict[int, list[_Sink]] = {}  # thread id -> its open blocks, innermost last
_lock = threading.Lock()
_next_show: Callable[[Any], None] | None = None  # the hook the router found (unrouted warnings go there)
_every_time_blocks = 0


class _WhileEveryTimeBlocksAreOpen:
    """The message pattern of the every_time filter: it matches every text while such a block is open
    anywhere, and none otherwise (the filters call ``match`` on it as on a compiled pattern)."""

    def match(self, text: str) -> bool:
        return _every_time_blocks > 0

    def __repr__(self) -> str:
        return "<while corrkit every_time blocks are open>"


_EVERY_TIME = ("always", _WhileEveryTimeBlocksAreOpen(), Warning, None, 0)  # installed once, never removed


def _route(msg: Any) -> None:
    for sink, categories, keeps_messages in reversed(_sinks.get(threading.get_ident(), ())):
        if issubclass(msg.category, categories):
            if keeps_messages:
                sink.append(msg)
            elif str(msg.message) not in sink:
                sink.append(str(msg.message))
            return
    (_next_show or warnings._showwarnmsg_impl)(msg)


def _shown_always() -> tuple[type[Warning], ...]:
    from .errors import ShapeWarning
    from .landmarks import LandmarkWarning
    from .pickpoints import SnapWarning
    from .plugin_spec import ParameterWarning
    from .session import SessionWarning

    return ShapeWarning, LandmarkWarning, SnapWarning, ParameterWarning, SessionWarning


def _install_router() -> None:
    global _next_show
    with _lock:
        if warnings._showwarnmsg is not _route:
            _next_show = warnings._showwarnmsg
            warnings._showwarnmsg = _route


def _install() -> None:
    _install_router()
    with _lock:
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
    """Count the open ``every_time`` blocks; each entry makes sure :data:`_EVERY_TIME` comes first."""
    global _every_time_blocks
    with _lock:
        _every_time_blocks += 1 if on else -1
        if on and warnings.filters[:1] != [_EVERY_TIME]:
            if _EVERY_TIME in warnings.filters:  # (behind a filter added since: moved first, as simplefilter does)
                warnings.filters.remove(_EVERY_TIME)
            warnings.filters.insert(0, _EVERY_TIME)
        if on and _every_time_blocks == 1:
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
    try:
        with _sink((sink, categories if isinstance(categories, tuple) else (categories,), False)):
            yield sink
    finally:
        if every_time:
            _every_time(False)


@contextmanager
def _sink(entry: _Sink) -> Iterator[None]:
    key = threading.get_ident()
    _sinks.setdefault(key, []).append(entry)
    try:
        yield
    finally:
        stack = _sinks.get(key, [])
        for i in range(len(stack) - 1, -1, -1):  # by identity: two empty sinks are equal lists
            if stack[i] is entry:
                del stack[i]
                break
        if not stack:
            _sinks.pop(key, None)


def held_warnings(fn: Callable[..., T], *args: Any) -> tuple[Callable[[], T], list[warnings.WarningMessage]]:
    """For a helper thread: a call of ``fn(*args)`` that holds back every warning it shows, and the list
    they go into; the caller's thread passes the list to :func:`reissue` (:mod:`corrkit.threads`)."""
    held: list[warnings.WarningMessage] = []

    def call() -> T:
        _install_router()
        with _sink((held, (Warning,), True)):
            return fn(*args)

    return call, held


def reissue(held: list[warnings.WarningMessage]) -> None:
    """Show on this thread, in order, the warnings a helper held back: this thread's block takes them, or
    the hook behind it (stderr, a ``catch_warnings(record=True)``). The filters chose on the helper,
    where each was raised (its once-per-place registry, an ``error`` filter raising there)."""
    while held:
        warnings._showwarnmsg(held.pop(0))
