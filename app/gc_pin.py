"""Python's cyclic garbage collection pinned to the GUI thread.

CPython runs a collection in whichever thread crosses an allocation threshold. In this app that
is often a worker (loading a mesh, a re-match), and a collection there can destroy Qt objects
caught in reference cycles from the wrong thread: a QObject's destructor then waits for the GIL
while the GUI thread waits for the worker, and the app freezes (seen in the GUI tests: the loader
thread stuck in ``QObject::~QObject`` under ``gc_collect_main``). The remedy used by pyqtgraph
and calibre: disable automatic collection and collect from a timer on the GUI thread, with the
same per-generation thresholds as the interpreter's own.
"""

from __future__ import annotations

import gc

#: How often the GUI thread checks whether a collection is due (milliseconds).
INTERVAL_MS = 500

_timer = None
_was_enabled = True


def _collect_if_due() -> None:
    """Collect the oldest generation whose allocation count passed its threshold (as CPython would)."""
    counts, thresholds = gc.get_count(), gc.get_threshold()
    for generation in (2, 1, 0):
        if thresholds[generation] and counts[generation] > thresholds[generation]:
            gc.collect(generation)
            return


def install() -> None:
    """Disable automatic collection and collect on a GUI-thread timer instead. Idempotent.

    Needs a running ``QApplication``; call it from the GUI thread.
    """
    global _timer, _was_enabled
    if _timer is not None:
        return
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance()
    if app is None:
        raise RuntimeError("gc_pin.install needs a QApplication")
    _was_enabled = gc.isenabled()
    gc.disable()
    _timer = QTimer(app)
    _timer.setInterval(INTERVAL_MS)
    _timer.timeout.connect(_collect_if_due)
    _timer.start()


def uninstall() -> None:
    """Collect everything now, on this (GUI) thread, and give collection back to the interpreter."""
    global _timer
    if _timer is None:
        return
    _timer.stop()
    _timer.deleteLater()
    _timer = None
    gc.collect()
    if _was_enabled:
        gc.enable()


def installed() -> bool:
    """True while collection runs on the GUI-thread timer."""
    return _timer is not None
