"""Warnings on corrkit's helper threads, and the every_time filter against catch_warnings (tidy17).

``corrkit.threads.in_background`` (the smooth steps' setup) and ``in_row_blocks`` (numpy kernels on a
pool) run code on other threads. Until round 17 a warning raised there went to stderr: not into the
caller's ``thread_warnings`` block (the app's Run banner, a batch pair's notes). The every_time filter
was inserted into ``warnings.filters`` and removed again, so a ``catch_warnings`` block elsewhere that
overlapped it left it behind or took it away (review16, "Noticed and left").
"""

from __future__ import annotations

import threading
import warnings
from concurrent.futures import ThreadPoolExecutor

import pytest

from corrkit.thread_warnings import thread_warnings
from corrkit.threads import in_background, in_row_blocks, thread_budget


def _note(text: str, category: type[Warning] = UserWarning) -> None:
    warnings.warn(text, category, stacklevel=1)  # one place for every call: shown once by default


def _two_threads():
    return thread_budget(2)  # (a budget of 2 runs the helpers on their threads, even on one core)


def test_a_warning_in_the_background_reaches_the_callers_block_at_result():
    def setup() -> int:
        _note("singular matrix in the setup")
        return threading.get_ident()

    with _two_threads(), thread_warnings() as caught:
        future = in_background(setup)
        helper = future.result()
        assert caught == ["singular matrix in the setup"]
        assert future.result() == helper  # a second result(): the same value, no second note
    assert helper != threading.get_ident() and caught == ["singular matrix in the setup"]


def test_a_warning_before_an_error_in_the_background_is_kept():
    def setup() -> None:
        _note("a note before the failure")
        raise ValueError("failed")

    with _two_threads(), thread_warnings() as caught:
        with pytest.raises(ValueError):
            in_background(setup).result()
    assert caught == ["a note before the failure"]


def test_warnings_in_row_blocks_reach_the_callers_block():
    names: set[str] = set()

    def work(start: int, stop: int) -> None:
        names.add(threading.current_thread().name)
        _note(f"rows {start}-{stop}")

    with _two_threads(), thread_warnings() as caught:
        in_row_blocks(1000, work, 2, min_rows=100)
    assert all(n.startswith("corrkit-rows") for n in names)
    assert caught == ["rows 0-500", "rows 500-1000"]


def test_a_record_block_of_the_caller_records_the_helpers_warning():
    """Outside any thread_warnings block (a script, pytest.warns) the caller's own record gets it too."""
    with _two_threads(), pytest.warns(RuntimeWarning, match="from the helper"):
        in_background(_note, "from the helper", RuntimeWarning).result()


def _times_shown(text: str, repeats: int = 3) -> int:
    """How often ``repeats`` identical warnings from one place reach ``showwarning`` (no filter added)."""
    shown: list[str] = []
    old = warnings.showwarning
    warnings.showwarning = lambda message, *args, **kwargs: shown.append(str(message))
    try:
        for _ in range(repeats):
            _note(text)
    finally:
        warnings.showwarning = old
    return len(shown)


def _times_shown_elsewhere(text: str) -> int:
    """:func:`_times_shown` on another thread (one with no block of its own)."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(_times_shown, text).result()


def test_the_every_time_filter_acts_while_a_block_is_open_only():
    with thread_warnings(every_time=True):
        assert _times_shown_elsewhere("a repeat inside") == 3
    assert _times_shown("a repeat after") == 1


def test_the_every_time_filter_is_not_left_behind_by_a_catch_warnings_block():
    """An every_time block that ends while a catch_warnings block begun inside it is open (review16's
    first case): that block's exit put back the filters of its entry, which held the every_time filter."""
    block = thread_warnings(every_time=True)
    block.__enter__()
    other = warnings.catch_warnings()
    other.__enter__()
    block.__exit__(None, None, None)
    other.__exit__(None, None, None)
    assert _times_shown("a repeat after both") == 1


def test_the_every_time_filter_outlives_a_catch_warnings_block_that_ends_inside():
    """review16's second case: a catch_warnings block begun before two pairs' blocks and ended while they
    are open took the filter away, and the second pair lost the note it shares with the first."""
    with thread_warnings(every_time=True):  # a pair run earlier in this process
        pass
    other = warnings.catch_warnings()
    other.__enter__()
    first = thread_warnings(every_time=True)
    first_notes = first.__enter__()
    second = thread_warnings(every_time=True)
    second_notes = second.__enter__()
    other.__exit__(None, None, None)
    _note("a note both pairs raise")  # (the inner block on this thread: the second pair)
    second.__exit__(None, None, None)
    _note("a note both pairs raise")  # the first pair
    first.__exit__(None, None, None)
    assert second_notes == ["a note both pairs raise"]
    assert first_notes == ["a note both pairs raise"]
