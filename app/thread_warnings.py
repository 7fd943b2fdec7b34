"""Warnings raised on one thread, collected for the window instead of going to stderr.

``warnings.catch_warnings`` is process-global: a block recording on one thread took every other
thread's warnings too (round 14: a load's list got a concurrent re-match's). So the app collects
warnings only here: :func:`thread_warnings` routes the warnings shown on *its own thread* into a list
and leaves every other thread's as they were. The loader (a task with ``capture_warnings``), a
landmark load and the re-match all use it.

The router replaces ``warnings._showwarnmsg`` (the hook every shown warning passes through, which the
module invites replacing), not ``warnings.showwarning``: a ``catch_warnings(record=True)`` block on
another thread swaps ``showwarning`` for the default while it lasts and restores, on exit, the one it
found on entry, so a router there took the re-match's warnings into that block's list and was lost
when a block begun before it ended. ``catch_warnings`` leaves ``_showwarnmsg`` alone.

Python shows a warning once per place by default, and the Run (or an earlier load or re-match) may
have shown it already; every use therefore makes sure every warning of :data:`SHOWN_ALWAYS` (corrkit's
notes about a file: a mesh, landmarks, picked points, parameters, a session) is shown (``always``; a
``catch_warnings`` block elsewhere, a test's, may have dropped that filter on exit), so each load's
and re-match's notes reach the window.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_sinks: dict[int, list[str]] = {}
_install_lock = threading.Lock()
_next_show: Callable[[Any], None] | None = None  # the hook the router found (other threads' warnings go there)


def _route(msg: Any) -> None:
    sink = _sinks.get(threading.get_ident())
    if sink is None:
        (_next_show or warnings._showwarnmsg_impl)(msg)
        return
    text = str(msg.message)
    if text not in sink:
        sink.append(text)


def _shown_always() -> tuple[type[Warning], ...]:
    from corrkit.errors import ShapeWarning
    from corrkit.landmarks import LandmarkWarning
    from corrkit.pickpoints import SnapWarning
    from corrkit.plugin_spec import ParameterWarning
    from corrkit.session import SessionWarning

    return ShapeWarning, LandmarkWarning, SnapWarning, ParameterWarning, SessionWarning


def _install() -> None:
    global _next_show
    with _install_lock:
        if warnings._showwarnmsg is not _route:
            _next_show = warnings._showwarnmsg
            warnings._showwarnmsg = _route
        for category in _shown_always():
            if not any(f[0] == "always" and f[2] is category for f in warnings.filters):
                warnings.filterwarnings("always", category=category)


@contextmanager
def thread_warnings() -> Iterator[list[str]]:
    """Collect the texts of the warnings raised on this thread inside the block (each once, in order).

    A block inside another on the same thread collects the inner warnings alone; the outer one goes
    on collecting after it."""
    _install()
    sink: list[str] = []
    key = threading.get_ident()
    outer = _sinks.get(key)
    _sinks[key] = sink
    try:
        yield sink
    finally:
        if outer is None:
            _sinks.pop(key, None)
        else:
            _sinks[key] = outer
