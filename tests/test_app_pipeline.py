"""The workbench with real widgets: the pipeline panel, step-by-step runs on a worker (pause, resume,
cancel), generated parameter forms and presets. Exports, sessions and "Copy as command" are in
test_app_exports_and_sessions.py, the live plot and error colours in test_app_live_plot.py; the
shared steps in workbench_fixtures.py.

Runs use IFM* (``ifm`` with ``samples=500``) on a copy of the bundled sample pair (1157 and 1634
vertices, exact ground truth and five landmarks).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from app_fixtures import ARTIFACTS
from workbench_fixtures import (
    assert_target_colours_follow_map,
    choose_refiner,
    open_sample_pair,
    wait_for_step,
    wait_until_idle,
)

pytestmark = [pytest.mark.gui, pytest.mark.usefixtures("warm_sample_cache")]  # (the tests are about the window)


def test_ifm_star_by_step_then_by_run(qtbot, window, sample_copy):
    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    panel, plot, ctl = wb.panel, wb.plot, wb.controller
    choose_refiner(window, "ifm*")
    s = panel.settings()
    assert s.refiner == "ifm" and s.refine_params["samples"] == 500 and s.label == "ifm*"

    # The first Step computes the initial map and shows step 0; every later Step is one iteration.
    panel.step_button.click()
    wait_for_step(qtbot, wb, 0)
    qtbot.waitUntil(lambda: ctl.mode == "paused", timeout=5000)
    assert plot.point_count() == 1 and len(ctl.history) == 1
    assert panel.k_label.text() == "k = 30" and "ms" in panel.time_label.text()
    np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
    assert_target_colours_follow_map(window)
    maps = [window.model.p2p.copy()]
    for i in (1, 2, 3):
        panel.step_button.click()
        wait_for_step(qtbot, wb, i)
        qtbot.waitUntil(lambda: ctl.mode == "paused", timeout=5000)
        qtbot.wait(50)  # a Step that was not asked for would arrive here
        assert ctl.last.state.step == i and plot.point_count() == i + 1 and len(ctl.history) == i + 1
        assert panel.k_label.text() == f"k = {ctl.last.state.k}"
        np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
        assert_target_colours_follow_map(window)
        maps.append(window.model.p2p.copy())
    assert [r["k"] for r in ctl.history] == [30, 30, 35, 40]
    assert any((a != b).any() for a, b in zip(maps[:-1], maps[1:], strict=True))  # the map changes as it refines
    assert "step 3" in window.model.map_label and all(np.isfinite(r["mean_error"]) for r in ctl.history)
    assert ctl.active.worker_thread_id != threading.get_ident()  # the numerics run on the worker

    # Resume (or Run) runs the same run to the end: one point per step.
    assert panel.resume_button.isEnabled() and panel.run_button.isEnabled()
    panel.resume_button.click()
    wait_until_idle(qtbot, wb)
    last = ctl.last
    assert last.state.final and last.state.k == 100 and last.state.step == 17  # 15 IFM steps + 2 smooth steps
    assert plot.point_count(1) == 18 == len(ctl.runs_rows(1))
    assert plot.tabs.isTabEnabled(1)  # CQC available after a run with ground truth
    assert float(np.mean(last.errors)) < 0.02 and "CQC AUC" in panel.status_label.text()
    init_first = ctl.init_cache[1]

    # Run starts a second run from the same initial map; the first run's curve stays.
    panel.run_button.click()
    wait_until_idle(qtbot, wb)
    assert ctl.init_cache[1] is init_first
    assert set(plot.runs) == {1, 2} and plot.point_count(1) == 18 and plot.point_count(2) == 18
    np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
    # x = iteration and the intrinsic measures need no ground truth
    plot.set_x("step")
    plot.set_metric("smoothness")
    x, y = plot.runs[2]["curve"].getData()
    assert list(x) == list(range(18)) and np.all(y > 0.5)


def test_cancel_mid_run_keeps_the_last_map_and_ui_stays_live(qtbot, window, sample_copy, monkeypatch):
    """While the worker is held inside a step (the refiner waits on an event before handing over step
    6), the UI thread must go on handling events: a timer ticks and Cancel takes effect at once. Had
    the run worked on the UI thread, no tick could fall inside the hold (the test fails). No wall-clock
    bound: a loaded machine slows the ticks, it does not stop them (round 15; the bound of 1 s on the
    longest gap between ticks failed under load)."""
    from PySide6.QtCore import QTimer

    import corrkit.pipeline

    hold_at = 6
    inside, holding, release = threading.Event(), threading.Event(), threading.Event()
    real_refine = corrkit.pipeline.refine

    def held_refine(*args, **kwargs):
        for state in real_refine(*args, **kwargs):
            if state.step == hold_at and not inside.is_set():
                inside.set()
                holding.set()
                release.wait(60)
                holding.clear()
            yield state

    monkeypatch.setattr(corrkit.pipeline, "refine", held_refine)
    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    panel, plot, ctl = wb.panel, wb.plot, wb.controller
    choose_refiner(window, "ifm", k_step=1)  # 71 full-resolution steps: the hold comes midway
    held_ticks: list[int] = []
    timer = QTimer()
    timer.timeout.connect(lambda: held_ticks.append(1) if holding.is_set() else None)
    timer.start(20)
    try:
        panel.run_button.click()
        assert ctl.mode == "running" and panel.cancel_button.isEnabled()
        wait_for_step(qtbot, wb, 4)
        # mid-run screenshot of the whole window (views, pipeline panel, live plot)
        ARTIFACTS.mkdir(exist_ok=True)
        window.render_all()
        assert window.grab().save(str(ARTIFACTS / "app_pipeline_midrun.png"))
        qtbot.waitUntil(inside.is_set, timeout=120000)
        qtbot.waitUntil(lambda: len(held_ticks) >= 3, timeout=60000)  # the event loop runs during the step
        wait_for_step(qtbot, wb, hold_at - 1)
        worker = ctl.active.thread
        panel.cancel_button.click()  # honoured at once, the worker still inside its step
        assert worker.is_alive() and holding.is_set()
        kept = ctl.last
        assert not ctl.running and ctl.mode == "idle" and not kept.state.final and kept.state.step == hold_at - 1
        assert "cancelled" in panel.status_label.text() and f"step {kept.state.step}" in panel.status_label.text()
        n_points, n_rows = plot.point_count(), len(ctl.history)
    finally:
        release.set()
        timer.stop()
    qtbot.waitUntil(lambda: not worker.is_alive(), timeout=120000)  # it finishes its step and stops
    qtbot.wait(50)  # anything it posted before it ended is handled (and dropped)
    assert plot.point_count() == n_points and len(ctl.history) == n_rows and ctl.last is kept
    np.testing.assert_array_equal(window.model.p2p, kept.p2p)
    assert_target_colours_follow_map(window)
    assert panel.run_button.isEnabled() and panel.reset_button.isEnabled()
    print(f"UI timer: {len(held_ticks)} ticks while the worker was held; UI per step "
          f"{1000 * np.median(ctl.ui_seconds):.1f} ms median")
    # Reset shows the initial map again
    panel.reset_button.click()
    np.testing.assert_array_equal(window.model.p2p, ctl.init_cache[1].p2p)
    assert window.model.map_label == "initial map"


def test_pause_and_resume(qtbot, window, sample_copy):
    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    ctl = wb.controller
    choose_refiner(window, "ifm*", k_max=60)
    wb.panel.run_button.click()
    wait_for_step(qtbot, wb, 2)
    wb.panel.pause_button.click()
    qtbot.wait(800)
    at = ctl.last.state.step
    qtbot.wait(500)
    assert ctl.last.state.step == at and ctl.mode == "paused" and ctl.running
    wb.panel.resume_button.click()
    wait_until_idle(qtbot, wb)
    assert ctl.last.state.final and wb.plot.point_count() == len(ctl.history) == 10  # 0, 30..60, 2 smooth steps


def test_forms_for_a_plugin_registered_only_through_an_entry_point(qtbot, make_window, tmp_path, monkeypatch,
                                                                    sample_copy):
    from fake_plugin import install_fake_plugin
    from PySide6.QtWidgets import QCheckBox, QComboBox, QDoubleSpinBox, QSpinBox

    from corrkit.registry import registry

    root = install_fake_plugin(tmp_path / "site")
    monkeypatch.syspath_prepend(str(root))
    registry(refresh=True)
    try:
        window = make_window()
        panel = window.workbench.panel
        keys = [c.key for c in panel.refiner_chooser.choices]
        assert keys[:6] == ["ifm", "ifm*", "zoomout", "mwp", "icp", "nn"] and "shuffle-free" in keys
        assert panel.refiner_chooser.select("shuffle-free")
        form = panel.refiner_chooser.form()
        steps, mode = form.editors["steps"].widget, form.editors["mode"].widget
        assert isinstance(steps, QSpinBox) and (steps.minimum(), steps.maximum(), steps.value()) == (1, 10, 2)
        assert "how many no-op steps" in steps.toolTip() and "range [1 .. 10]" in steps.toolTip()
        assert isinstance(mode, QComboBox) and [mode.itemText(i) for i in range(mode.count())] == ["a", "b"]
        assert "testplugin = corrkit_testplugin:MANIFEST" in panel.refiner_chooser.description.text()
        # the built-in initialiser's form too: one editor per declared parameter, typed
        iform = panel.init_chooser.form()
        spec = registry().get("initialiser", "fmap")
        assert list(iform.editors) == [p.name for p in spec.params]
        assert isinstance(iform.editors["orientation"].widget, QCheckBox)
        assert isinstance(iform.editors["w_lap"].widget, QDoubleSpinBox)
        assert iform.editors["w_lap"].value() == pytest.approx(0.01)
        assert iform.values() == spec.resolve({})
        # optional parameters: unticked = none
        panel.refiner_chooser.select("ifm")
        samples = panel.refiner_chooser.form().editors["samples"]
        assert samples.value() is None and not samples.widget.isEnabled()
        samples.set_value(300)
        assert samples.value() == 300 and panel.refiner_chooser.form().values()["samples"] == 300
        # the third-party refiner runs from the generated form
        panel.refiner_chooser.select("shuffle-free")
        steps.setValue(3)
        mode.setCurrentIndex(1)
        assert panel.settings().refine_params == {"steps": 3, "mode": "b"}
        open_sample_pair(qtbot, window, sample_copy)
        panel.run_button.click()
        wb = window.workbench
        wait_until_idle(qtbot, wb)
        assert wb.controller.last.state.final and wb.plot.point_count() == 4
        assert "shuffle-free (steps=3, mode=b)" in wb.plot.runs[1]["label"]
    finally:
        monkeypatch.undo()
        registry(refresh=True)


def test_landmark_change_marks_the_map_stale_and_offers_reinitialisation(qtbot, window, sample_copy):
    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    panel, ctl, m = wb.panel, wb.controller, window.model
    choose_refiner(window, "ifm*")
    panel.step_button.click()
    wait_for_step(qtbot, wb, 0)
    assert panel.stale_frame.isHidden()
    m.add_landmark(100, 200, "extra")
    assert ctl.stale and not panel.stale_frame.isHidden() and "stale" in m.map_label
    assert "stale" in window.legend.text
    before = ctl.init_cache[1]
    panel.reinit_button.click()
    qtbot.waitUntil(lambda: ctl.init_cache is not None and ctl.init_cache[1] is not before
                    and ctl.last is not None and ctl.last.run_id == 2, timeout=60000)
    assert not ctl.stale and panel.stale_frame.isHidden()
    assert len(ctl.init_cache[0][4]) == 6 and ctl.last.state.step == 0
    m.undo_stack.undo()
    assert ctl.stale and not panel.stale_frame.isHidden()


def test_presets_save_and_load(qtbot, window, tmp_path, dialogs):
    panel = window.workbench.panel
    choose_refiner(window, "ifm*", k_max=60, direction="pushforward")
    panel.init_chooser.form().set_values({"k": 20, "orientation": False})
    path = panel.save_preset(tmp_path / "p.json")
    import json

    data = json.loads(path.read_text())
    assert data["refiner"] == {"name": "ifm", "variant": "ifm*",
                               "params": {"k_max": 60, "direction": "pushforward", "samples": 500}}
    assert data["initialiser"]["params"] == {"k": 20, "orientation": False}
    panel.refiner_chooser.select("zoomout")
    panel.init_chooser.form().reset_defaults()
    panel.load_preset(path)
    s = panel.settings()
    assert panel.refiner_chooser.current_key() == "ifm*"
    assert (s.refine_params["k_max"], s.refine_params["samples"], s.refine_params["direction"]) == (
        60, 500, "pushforward")
    assert s.init_params["k"] == 20 and s.init_params["orientation"] is False
    data["refiner"] = {"name": "nope", "params": {}}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    from corrkit.errors import CorrkitError

    with pytest.raises(CorrkitError, match="no refiner called 'nope' is installed"):
        panel.load_preset(tmp_path / "bad.json")
    data["refiner"] = {"name": "ifm", "params": {"k_maxx": 3}}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(CorrkitError, match="has no parameter 'k_maxx'"):
        panel.load_preset(tmp_path / "bad.json")


def test_initialiser_form_shows_the_hypothesis_search(qtbot, window):
    """Issue 16: the fmap form carries the search's declared parameters, typed, and they reach the run."""
    from PySide6.QtWidgets import QComboBox, QSpinBox

    panel = window.workbench.panel
    assert panel.init_chooser.select("fmap")
    form = panel.init_chooser.form()
    search, hyp, seed = (form.editors[n].widget for n in ("search", "hypotheses", "seed"))
    assert isinstance(search, QComboBox)
    assert [search.itemText(i) for i in range(search.count())] == ["auto", "on", "off"]
    assert search.currentText() == "auto" and "at most four landmarks" in search.toolTip()
    assert isinstance(hyp, QSpinBox) and (hyp.minimum(), hyp.maximum(), hyp.value()) == (1, 256, 32)
    assert isinstance(seed, QSpinBox) and seed.value() == 0
    assert all(w.isVisibleTo(window) for w in (search, hyp, seed))
    search.setCurrentIndex(2)
    hyp.setValue(8)
    params = panel.settings().init_params
    assert (params["search"], params["hypotheses"], params["seed"]) == ("off", 8, 0)


def test_a_run_cancelled_during_its_initial_map_sets_nothing_more_up(qtbot, window, sample_copy, monkeypatch):
    # The worker went on to build the ground truth's geodesic evaluator (and the refiner) for a run
    # cancelled while its initial map was computing: seconds of work nobody would see.
    import corrkit.metrics
    import corrkit.pipeline

    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    started, release, returned, built = threading.Event(), threading.Event(), threading.Event(), []
    real_initial_map = corrkit.pipeline.initial_map

    def slow_initial_map(*args, **kwargs):
        started.set()
        release.wait(30)
        try:
            return real_initial_map(*args, **kwargs)
        finally:
            returned.set()

    class Evaluator(corrkit.metrics.GeodesicErrorEvaluator):
        def __init__(self, *args, **kwargs):
            built.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(corrkit.pipeline, "initial_map", slow_initial_map)
    monkeypatch.setattr(corrkit.metrics, "GeodesicErrorEvaluator", Evaluator)
    wb.panel.run_button.click()
    qtbot.waitUntil(started.is_set, timeout=60000)
    wb.panel.cancel_button.click()
    assert not wb.controller.running
    release.set()
    qtbot.waitUntil(returned.is_set, timeout=120000)  # the worker returns from the initial map
    qtbot.wait(500)
    assert built == []
    wait_until_idle(qtbot, wb)
    assert wb.panel.run_button.isEnabled()
