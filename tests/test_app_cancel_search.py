"""Cancel while the initial map's hypothesis search runs (corrkit.cancel in the app's workers).

The run's worker computes the initial map inside a ``corrkit.cancel.cancellable`` block: a Cancel
stops the search at its next checkpoint, the app is idle at once, and the landmarks and the map
shown before stay. The search's stages show in the status line while it runs. The re-match worker
(a landmark edit) stops its search the same way when a newer edit supersedes it.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from workbench_fixtures import open_sample_pair, run_ifm_star, wait_until_idle

pytestmark = [pytest.mark.gui, pytest.mark.usefixtures("warm_sample_cache")]  # (the tests are about the window)


def _blocking_scores(monkeypatch):
    """Make the search's first candidate score wait for ``go``; returns ``(entered, go, calls)``."""
    import corrkit.map_scores

    entered, go, calls = threading.Event(), threading.Event(), []
    original = corrkit.map_scores.ranking_scores

    def scores(*args, **kwargs):
        calls.append(threading.current_thread().name)
        if len(calls) == 1:
            entered.set()
            go.wait(60)
        return original(*args, **kwargs)

    monkeypatch.setattr(corrkit.map_scores, "ranking_scores", scores)
    return entered, go, calls


def _landmark_pairs(model) -> list[tuple[int, int]]:
    return [(lm.source, lm.target) for lm in model.landmarks]


def test_cancel_during_the_search_returns_to_idle_and_keeps_the_landmarks_and_the_map(qtbot, window, sample_copy,
                                                                                   monkeypatch):
    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    panel, ctl = wb.panel, wb.controller
    run_ifm_star(qtbot, window)  # the map shown before: IFM* from the plain fit (five landmarks: no search)
    previous, landmarks, init_cache = window.model.p2p.copy(), _landmark_pairs(window.model), ctl.init_cache
    assert panel.init_chooser.select("fmap")
    search = panel.init_chooser.form().editors["search"].widget
    search.setCurrentIndex(search.findText("on"))  # a new initial map, with the search
    entered, go, calls = _blocking_scores(monkeypatch)
    panel.run_button.click()
    run = ctl.active
    qtbot.waitUntil(entered.is_set, timeout=60000)
    qtbot.waitUntil(lambda: "hypothesis search: coarse refinement" in panel.status_label.text(), timeout=10000)
    panel.cancel_button.click()
    assert not ctl.running and ctl.mode == "idle" and panel.run_button.isEnabled()
    assert "cancelled before its first step" in panel.status_label.text()
    go.set()
    qtbot.waitUntil(lambda: not run.thread.is_alive(), timeout=60000)
    # the search stopped at the checkpoint before the next candidate's scores, not after the whole search
    assert len(calls) == 1
    qtbot.wait(200)  # anything the worker might still post has arrived
    np.testing.assert_array_equal(window.model.p2p, previous)
    assert _landmark_pairs(window.model) == landmarks and ctl.init_cache is init_cache
    assert not ctl.running and ctl.mode == "idle"
    # the app works on: the next run searches to the end and refines
    monkeypatch.undo()
    panel.run_button.click()
    wait_until_idle(qtbot, wb)
    assert ctl.last.state.final and "search" in ctl.init_cache[1].info
    assert _landmark_pairs(window.model) == landmarks


def test_a_newer_edit_stops_the_rematch_search_of_the_older_one(qtbot, make_window, sample_copy, monkeypatch):
    window = make_window(auto_rematch=True)
    open_sample_pair(qtbot, window, sample_copy)
    correction, model = window.app.correction, window.model
    model.delete_landmark(model.landmarks[0].uid)  # four landmarks: the re-match's initial map searches
    qtbot.waitUntil(lambda: not correction.running, timeout=120000)  # (and the session is prepared)
    entered, go, calls = _blocking_scores(monkeypatch)
    model.delete_landmark(model.landmarks[0].uid)
    assert correction.running
    qtbot.waitUntil(entered.is_set, timeout=60000)
    older = calls[0]
    model.delete_landmark(model.landmarks[0].uid)  # a newer edit while the older one's search waits
    go.set()
    qtbot.waitUntil(lambda: not correction.running, timeout=120000)
    # the older search stopped at its next checkpoint: no candidate scored after the one in progress
    assert calls.count(older) == 1
    assert any(name != older for name in calls)  # the newer re-match searched to the end
    assert len(model.landmarks) == 2 and correction.up_to_date
    # the map shown is the newer edit's: it keeps each of its landmark pairs
    np.testing.assert_array_equal(model.p2p[model.landmark_clean(1)], model.landmark_clean(0))
