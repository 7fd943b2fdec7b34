"""Warnings raised on one worker thread, collected for the window instead of going to stderr.

``warnings.catch_warnings`` is process-global (only the loader uses it, one load at a time), so a
re-match running beside a load or a Run needs another way: :func:`thread_warnings` routes the
warnings shown on *its own thread* into a list and leaves every other thread's as they were.

Python shows a warning once per place by default, and the Run (or an earlier re-match) may have
shown it already; the first use therefore shows every :class:`~corrkit.errors.ShapeWarning`
(``always``), so each re-match's notes reach the window.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

_sinks: dict[int, list[str]] = {}
_original_show = None


def _show(message, category, filename, lineno, file=None, line=None) -> None:
    sink = _sinks.get(threading.get_ident())
    if sink is not None:
        text = str(message)
        if text not in sink:
            sink.append(text)
        return
    (_original_show or warnings.showwarning)(message, category, filename, lineno, file, line)


def _install() -> None:
    global _original_show
    if warnings.showwarning is not _show:  # (a catch_warnings block may have put the previous one back)
        from corrkit.errors import ShapeWarning

        _original_show = warnings.showwarning
        warnings.showwarning = _show
        warnings.filterwarnings("always", category=ShapeWarning)


@contextmanager
def thread_warnings() -> Iterator[list[str]]:
    """Collect the texts of the warnings raised on this thread inside the block (each once, in order)."""
    _install()
    sink: list[str] = []
    key = threading.get_ident()
    _sinks[key] = sink
    try:
        yield sink
    finally:
        _sinks.pop(key, None)
