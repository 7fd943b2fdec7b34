"""Worker threads and Qt object lifetimes: collection on the GUI thread only, late results dropped."""

import gc
import threading

import pytest

pytest.importorskip("PySide6")


class _Cycle:
    """An object in a reference cycle that records the thread that finalised it."""

    finalised_in: list[str] = []

    def __init__(self):
        self.me = self

    def __del__(self):
        _Cycle.finalised_in.append(threading.current_thread().name)


def test_cycles_are_collected_on_the_gui_thread_only(qtbot):
    from corrkit_app import gc_pin

    _Cycle.finalised_in.clear()
    gc.collect()
    gc_pin.install()
    try:
        assert gc_pin.installed() and not gc.isenabled()
        _Cycle()  # garbage, reachable only from itself

        kept = []

        def allocate():  # crosses the collection thresholds, and keeps what it made (as a loader does)
            for _ in range(200_000):
                kept.append([[]])

        worker = threading.Thread(target=allocate, name="worker")
        worker.start()
        worker.join()
        assert _Cycle.finalised_in == []  # without the pin the worker would have collected it
        qtbot.waitUntil(lambda: bool(_Cycle.finalised_in), timeout=5000)
        assert _Cycle.finalised_in == [threading.current_thread().name]
    finally:
        gc_pin.uninstall()
    assert gc.isenabled() and not gc_pin.installed()


def test_without_the_pin_a_worker_would_collect_the_cycle():
    """The hazard is real: with automatic collection a worker thread finalises the cycle."""
    _Cycle.finalised_in.clear()
    gc.collect()
    assert gc.isenabled()
    _Cycle()

    def allocate():
        junk = []
        for _ in range(200_000):
            junk.append([[]])

    worker = threading.Thread(target=allocate, name="worker")
    worker.start()
    worker.join()
    assert _Cycle.finalised_in == ["worker"]


def test_a_result_posted_after_the_window_is_gone_is_dropped(qtbot):
    """A worker that finishes after its window was closed must not raise in its thread."""
    from shiboken6 import delete

    from corrkit_app.qt_bridge import QtDispatcher

    dispatcher = QtDispatcher()
    ran = []
    dispatcher.post(lambda: ran.append(1))
    qtbot.waitUntil(lambda: ran == [1], timeout=2000)
    delete(dispatcher)  # what closing the window does to its dispatcher
    dispatcher.post(lambda: ran.append(2))  # no RuntimeError
    qtbot.wait(50)
    assert ran == [1]


def test_at_exit_the_pin_collects_first_while_the_app_is_alive(tmp_path):
    """A process that pinned collection gives it back at exit, before PySide's and pyqtgraph's exit
    handlers: Qt objects caught in cycles are destroyed then, with the QApplication alive, not in
    PySide's teardown (which left an exception that made the exit status 120 at the end of
    benchmarks/app_rematch_latency.py)."""
    import os
    import subprocess
    import sys

    script = tmp_path / "pinned.py"
    script.write_text(
        "import atexit, gc\n"
        "from PySide6.QtCore import QObject\n"
        "from PySide6.QtWidgets import QApplication\n"
        "app = QApplication([])\n"
        "atexit.register(lambda: print('after the pin: collection on', gc.isenabled(), flush=True))\n"
        "from corrkit_app import gc_pin\n"
        "gc_pin.install()\n"
        "o = QObject()\n"
        "o.destroyed.connect(lambda *_: print('destroyed, app alive', QApplication.instance() is not None, "
        "flush=True))\n"
        "o.cycle = o\n"
        "del o\n"
        "print('exiting', flush=True)\n"
    )
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "exiting"
    assert "destroyed, app alive True" in lines[1:]
    assert lines.index("destroyed, app alive True") < lines.index("after the pin: collection on True")
    assert "Exception ignored" not in proc.stderr


def test_closing_waits_for_cancelled_tasks_to_stop():
    """TaskRunner.join_all (called by AppModel.shutdown after cancelling): a cancelled task that
    checks stops before it returns; one stuck in a call it cannot leave is waited for only until
    the timeout."""
    import time

    from corrkit_app.dispatch import CallQueue
    from corrkit_app.tasks import TaskRunner

    runner = TaskRunner(CallQueue())
    stopped = threading.Event()

    def cooperative(ctx):
        try:
            while True:
                ctx.check()
                time.sleep(0.01)
        finally:
            stopped.set()

    runner.start(cooperative, "cooperative")
    time.sleep(0.05)
    runner.cancel_all()
    assert runner.join_all(5.0) and stopped.is_set()
    release = threading.Event()
    runner.start(lambda ctx: release.wait(10.0), "stuck")
    runner.cancel_all()
    t = time.monotonic()
    assert not runner.join_all(0.2)  # still in its call: the wait ends at the timeout
    assert time.monotonic() - t < 2.0
    release.set()
    assert runner.join_all(5.0)
