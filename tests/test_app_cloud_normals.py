"""The app's Run on a clean point-cloud pair follows the core's ``cloud_normals`` (app/cloud_choice.py).

Truths from outside the app: ``corrkit.pipeline.run_match`` on the same files and settings (what
``corrkit match`` keeps), and the map the app showed before a Cancel."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from app_fixtures import open_and_wait
from workbench_fixtures import choose_refiner, wait_until_idle

pytestmark = pytest.mark.gui




def test_run_on_clean_clouds_gives_corrkit_matchs_map_and_says_which_normals(qtbot, window, clean_clouds):
    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    src, tgt = clean_clouds
    open_and_wait(qtbot, window, src, tgt)
    wb = window.workbench
    choose_refiner(window, "zoomout", k_max=30)
    s = wb.panel.settings()
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    core = run_match(Shape.load(src), Shape.load(tgt), None, s.initialiser, s.init_params, s.refiner, s.refine_params)
    np.testing.assert_array_equal(window.model.p2p, core.p2p)
    lines = [t for kind, t in window.messages if "cloud normals:" in t]
    assert lines and "kept (choose: confidence" in lines[-1]
    assert core.cloud_normals.split(" (")[0] in lines[-1]  # the same normals kept as corrkit match


def test_cancel_during_the_second_match_keeps_the_first_result(qtbot, window, clean_clouds, monkeypatch):
    import corrkit.pipeline

    real_initial_map = corrkit.pipeline.initial_map
    inside, release = threading.Event(), threading.Event()

    def held_initial_map(source, *args, **kwargs):  # the second match's (the PCA of 12's) start waits
        if source.is_point_cloud and source.normal_neighbours == 12:
            inside.set()
            release.wait(60)
        return real_initial_map(source, *args, **kwargs)

    monkeypatch.setattr(corrkit.pipeline, "initial_map", held_initial_map)
    src, tgt = clean_clouds
    open_and_wait(qtbot, window, src, tgt)
    wb, ctl = window.workbench, window.workbench.controller
    choose_refiner(window, "zoomout", k_max=30)
    try:
        wb.panel.run_button.click()
        qtbot.waitUntil(inside.is_set, timeout=120000)
        qtbot.waitUntil(lambda: ctl.last is not None and ctl.last.state.final, timeout=60000)
        kept, worker = ctl.last, ctl.active.thread  # the first match's final state is shown
        wb.panel.cancel_button.click()
        assert not ctl.running and ctl.mode == "idle"
    finally:
        release.set()
    qtbot.waitUntil(lambda: not worker.is_alive(), timeout=120000)
    qtbot.wait(50)
    assert ctl.last is kept and kept.state.final
    np.testing.assert_array_equal(window.model.p2p, kept.p2p)
    assert not [t for _kind, t in window.messages if "kept (choose" in t]  # no choice was made
