"""Python's cyclic garbage collection pinned to the GUI thread.

CPython runs a collection in whichever thread crosses an allocation threshold. In this app that
is often a worker (loading a mesh, a re-match), and a collection there can destroy Qt objects
caught in reference cycles from the wrong thread: a QObject's destructor then waits for the GIL
while the GUI thread waits for the worker, and the app freezes (seen in the GUI tests: the loader
thread stuck in ``QObject::~QObject`` under ``gc_collect_main``). The remedy, from pyqtgraph (a
dependency of the app) and used by calibre too: disable automatic collection and collect from a
timer on the GUI thread, with the interpreter's own per-generation thresholds.

At exit, collection is given back (:func:`uninstall`, registered with :mod:`atexit`, so it runs
before PySide's own exit handlers): otherwise the windows and views still caught in cycles were
destroyed by PySide's teardown, which called back into Python while the interpreter was shutting
down and left an exception set that the final flush of stdout reported
(``Exception ignored in: <_io.TextIOWrapper name='<stdout>'> TypeError: an integer is required``,
exit status 120, seen at the end of ``benchmarks/app_rematch_latency.py``).
"""

from __future__ import annotations

import atexit
import gc

#: How often the GUI thread checks whether a collection is due (seconds).
INTERVAL = 0.5

_collector = None
_was_enabled = True


def install() -> None:
    """Disable automatic collection and collect on a GUI-thread timer instead. Idempotent.

    The timer and its per-generation thresholds are pyqtgraph's
    (:class:`pyqtgraph.util.garbage_collector.GarbageCollector`); call this from the GUI thread
    of a running ``QApplication``.
    """
    global _collector, _was_enabled
    if _collector is not None:
        return
    from pyqtgraph.util.garbage_collector import GarbageCollector
    from PySide6.QtWidgets import QApplication

    if QApplication.instance() is None:
        raise RuntimeError("gc_pin.install needs a QApplication")
    _was_enabled = gc.isenabled()
    _collector = GarbageCollector(interval=INTERVAL)  # disables automatic collection
    atexit.unregister(uninstall)  # once, however often the app pins and unpins
    atexit.register(uninstall)


def uninstall() -> None:
    """Collect everything now, on this (GUI) thread, and give collection back to the interpreter."""
    global _collector
    if _collector is None:
        return
    try:
        _collector.timer.stop()
        _collector.timer.deleteLater()
    except RuntimeError:  # the QApplication (and the timer with it) is already gone
        pass
    _collector = None
    gc.collect()
    if _was_enabled:
        gc.enable()


def installed() -> bool:
    """True while collection runs on the GUI-thread timer."""
    return _collector is not None
