"""The re-match's warning collector beside another thread's ``catch_warnings(record=True)`` (review14).

The loader (a task with ``capture_warnings``) and ``load_landmarks`` (the UI thread) recorded warnings
with ``catch_warnings`` until round 15, which swaps the process-global ``warnings.showwarning`` for the
default and restores, on exit, the one it found on entry. They use the collector now too (fix15); a
``catch_warnings`` block elsewhere (a library, a test) still must not take the collector's warnings.
"""

from __future__ import annotations

import threading
import warnings

from corrkit.thread_warnings import thread_warnings


def _in_thread(fn) -> None:
    t = threading.Thread(target=fn)
    t.start()
    t.join()


def test_a_record_block_on_another_thread_neither_takes_nor_uninstalls_the_collector():
    """While another thread records (a load), the re-match's warnings went into that thread's list (the
    load reported them, the banner not); once it ended, they went to stderr."""
    mine: list[str] = []
    others: list[str] = []
    inside = threading.Event()
    leave = threading.Event()
    left = threading.Event()

    def loader() -> None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            inside.set()
            leave.wait(10)
        others.extend(str(w.message) for w in caught)
        left.set()

    def rematch() -> None:
        with thread_warnings() as sink:
            inside.wait(10)
            warnings.warn("during the load", stacklevel=1)
            leave.set()
            left.wait(10)
            warnings.warn("after the load", stacklevel=1)
            mine.extend(sink)

    t = threading.Thread(target=loader)
    t.start()
    _in_thread(rematch)
    t.join()
    assert mine == ["during the load", "after the load"]
    assert others == []


def test_the_collector_installed_inside_a_record_block_survives_its_end():
    """A first re-match starting inside a load's record block: the block's exit put the old showwarning
    back, and the rest of that re-match's warnings went to stderr."""
    mine: list[str] = []
    started = threading.Event()
    go_on = threading.Event()

    def rematch() -> None:
        with thread_warnings() as sink:
            started.set()
            go_on.wait(10)
            warnings.warn("after the block", stacklevel=1)
            mine.extend(sink)

    t = threading.Thread(target=rematch)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        t.start()
        started.wait(10)
    go_on.set()
    t.join()
    assert mine == ["after the block"]
