"""The workbench with real widgets: the pipeline panel, step-by-step runs on a worker, the live plot,
generated parameter forms, presets, exports, sessions and "Copy as command".

Runs use IFM* (``ifm`` with ``samples=500``) on a copy of the bundled sample pair (1157 and 1634
vertices, exact ground truth and five landmarks).
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest
from app_fixtures import ARTIFACTS

pytestmark = pytest.mark.gui


@pytest.fixture
def sample_copy(tmp_path):
    """The bundled sample pair copied to a private folder (sessions may be tampered with)."""
    from corrkit.samples import sample_pair

    folder = tmp_path / "sample"
    folder.mkdir()
    return {k: shutil.copy(p, folder / p.name) for k, p in sample_pair().items()}


def _open(qtbot, window, files):
    window.open_pair(files["source"], files["target"], gt=[files["gt"]], landmarks=[files["landmarks"]])
    qtbot.waitUntil(lambda: not window.loading, timeout=60000)
    assert window.model.has_pair and window.model.gt is not None and len(window.model.landmarks) == 5


def _choose(window, key, **values):
    panel = window.workbench.panel
    assert panel.refiner_chooser.select(key)
    if values:
        c = panel.refiner_chooser.current()
        c.form.set_values({**c.overrides, **values})


def _wait_step(qtbot, wb, step, timeout=60000):
    qtbot.waitUntil(lambda: wb.controller.last is not None and wb.controller.last.state.step >= step,
                    timeout=timeout)


def _wait_idle(qtbot, wb, timeout=120000):
    qtbot.waitUntil(lambda: wb.idle, timeout=timeout)


def _target_colours_follow_map(window):
    from corrkit_app.colors import pull_back

    tv = window.views[1]
    np.testing.assert_array_equal(tv.colors, pull_back(window.colouring.source_colors, window.model.p2p))


def test_ifm_star_by_step_then_by_run(qtbot, window, sample_copy):
    _open(qtbot, window, sample_copy)
    wb = window.workbench
    panel, plot, ctl = wb.panel, wb.plot, wb.controller
    _choose(window, "ifm*")
    s = panel.settings()
    assert s.refiner == "ifm" and s.refine_params["samples"] == 500 and s.label == "ifm*"

    # The first Step computes the initial map and shows step 0; every later Step is one iteration.
    panel.step_button.click()
    _wait_step(qtbot, wb, 0)
    qtbot.waitUntil(lambda: ctl.mode == "paused", timeout=5000)
    assert plot.point_count() == 1 and len(ctl.history) == 1
    assert panel.k_label.text() == "k = 30" and "ms" in panel.time_label.text()
    np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
    _target_colours_follow_map(window)
    maps = [window.model.p2p.copy()]
    for i in (1, 2, 3):
        panel.step_button.click()
        _wait_step(qtbot, wb, i)
        qtbot.waitUntil(lambda: ctl.mode == "paused", timeout=5000)
        qtbot.wait(50)  # a Step that was not asked for would arrive here
        assert ctl.last.state.step == i and plot.point_count() == i + 1 and len(ctl.history) == i + 1
        assert panel.k_label.text() == f"k = {ctl.last.state.k}"
        np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
        _target_colours_follow_map(window)
        maps.append(window.model.p2p.copy())
    assert [r["k"] for r in ctl.history] == [30, 30, 35, 40]
    assert any((a != b).any() for a, b in zip(maps[:-1], maps[1:], strict=True))  # the map changes as it refines
    assert "step 3" in window.model.map_label and all(np.isfinite(r["mean_error"]) for r in ctl.history)
    assert ctl.active.worker_thread_id != threading.get_ident()  # the numerics run on the worker

    # Resume (or Run) runs the same run to the end: one point per step.
    assert panel.resume_button.isEnabled() and panel.run_button.isEnabled()
    panel.resume_button.click()
    _wait_idle(qtbot, wb)
    last = ctl.last
    assert last.state.final and last.state.k == 100 and last.state.step == 17  # 15 IFM steps + 2 smooth steps
    assert plot.point_count(1) == 18 == len(ctl.runs_rows(1))
    assert plot.tabs.isTabEnabled(1)  # CQC available after a run with ground truth
    assert float(np.mean(last.errors)) < 0.02 and "CQC AUC" in panel.status_label.text()
    init_first = ctl.init_cache[1]

    # Run starts a second run from the same initial map; the first run's curve stays.
    panel.run_button.click()
    _wait_idle(qtbot, wb)
    assert ctl.init_cache[1] is init_first
    assert set(plot.runs) == {1, 2} and plot.point_count(1) == 18 and plot.point_count(2) == 18
    np.testing.assert_array_equal(window.model.p2p, ctl.last.p2p)
    # x = iteration and the intrinsic measures need no ground truth
    plot.set_x("step")
    plot.set_metric("smoothness")
    x, y = plot.runs[2]["curve"].getData()
    assert list(x) == list(range(18)) and np.all(y > 0.5)


def test_cancel_mid_run_keeps_the_last_map_and_ui_stays_live(qtbot, window, sample_copy):
    from PySide6.QtCore import QElapsedTimer, QTimer

    _open(qtbot, window, sample_copy)
    wb = window.workbench
    panel, plot, ctl = wb.panel, wb.plot, wb.controller
    _choose(window, "ifm", k_step=1)  # 71 full-resolution steps: long enough to cancel midway
    ticks, gaps, clock = [], [], QElapsedTimer()
    clock.start()

    def tick():
        gaps.append(clock.restart())
        ticks.append(1)

    timer = QTimer()
    timer.timeout.connect(tick)
    timer.start(20)
    panel.run_button.click()
    assert ctl.mode == "running" and panel.cancel_button.isEnabled()
    _wait_step(qtbot, wb, 4)
    # mid-run screenshot of the whole window (views, pipeline panel, live plot)
    ARTIFACTS.mkdir(exist_ok=True)
    shot_at = len(gaps)
    window.render_all()
    assert window.grab().save(str(ARTIFACTS / "app_pipeline_midrun.png"))
    qtbot.wait(30)
    skip = set(range(shot_at, len(gaps) + 1))  # the test's own screenshot work on the GUI thread
    _wait_step(qtbot, wb, 6)
    panel.cancel_button.click()
    timer.stop()
    kept = ctl.last
    assert not ctl.running and ctl.mode == "idle" and not kept.state.final
    assert "cancelled" in panel.status_label.text() and f"step {kept.state.step}" in panel.status_label.text()
    n_points, n_rows = plot.point_count(), len(ctl.history)
    run = None
    qtbot.wait(1500)  # the worker finishes its step in progress; its result is dropped
    assert plot.point_count() == n_points and len(ctl.history) == n_rows and ctl.last is kept
    np.testing.assert_array_equal(window.model.p2p, kept.p2p)
    _target_colours_follow_map(window)
    assert panel.run_button.isEnabled() and panel.reset_button.isEnabled()
    # the event loop kept running while the refinement worked
    longest = max(g for i, g in enumerate(gaps) if i > 0 and i not in skip)
    assert len(ticks) > 10 and longest < 1000, (len(ticks), longest)
    print(f"UI timer: {len(ticks)} ticks, longest gap {longest} ms; UI per step "
          f"{1000 * np.median(ctl.ui_seconds):.1f} ms median")
    # Reset shows the initial map again
    panel.reset_button.click()
    np.testing.assert_array_equal(window.model.p2p, ctl.init_cache[1].p2p)
    assert window.model.map_label == "initial map" and run is None


def test_pause_and_resume(qtbot, window, sample_copy):
    _open(qtbot, window, sample_copy)
    wb = window.workbench
    ctl = wb.controller
    _choose(window, "ifm*", k_max=60)
    wb.panel.run_button.click()
    _wait_step(qtbot, wb, 2)
    wb.panel.pause_button.click()
    qtbot.wait(800)
    at = ctl.last.state.step
    qtbot.wait(500)
    assert ctl.last.state.step == at and ctl.mode == "paused" and ctl.running
    wb.panel.resume_button.click()
    _wait_idle(qtbot, wb)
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
        _open(qtbot, window, sample_copy)
        panel.run_button.click()
        wb = window.workbench
        _wait_idle(qtbot, wb)
        assert wb.controller.last.state.final and wb.plot.point_count() == 4
        assert "shuffle-free (steps=3, mode=b)" in wb.plot.runs[1]["label"]
    finally:
        monkeypatch.undo()
        registry(refresh=True)


def test_landmark_change_marks_the_map_stale_and_offers_reinitialisation(qtbot, window, sample_copy):
    _open(qtbot, window, sample_copy)
    wb = window.workbench
    panel, ctl, m = wb.panel, wb.controller, window.model
    _choose(window, "ifm*")
    panel.step_button.click()
    _wait_step(qtbot, wb, 0)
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
    _choose(window, "ifm*", k_max=60, direction="pushforward")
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


def _run_ifm_star(qtbot, window, **values):
    _choose(window, "ifm*", **values)
    window.workbench.panel.run_button.click()
    _wait_idle(qtbot, window.workbench)
    assert window.workbench.controller.last.state.final


def test_export_menu_writes_every_file_and_they_read_back(qtbot, window, sample_copy, tmp_path):
    import pymeshlab

    from corrkit.export import read_metrics_csv, read_session
    from corrkit.landmarks import read_landmarks
    from corrkit.mapio import read_p2p

    _open(qtbot, window, sample_copy)
    _run_ifm_star(qtbot, window, k_max=50)
    wb, m = window.workbench, window.model
    S, T = m.source, m.target
    assert window.actions["export_all"].isEnabled()
    import matplotlib

    backend = matplotlib.get_backend()
    files = wb.export_to(tmp_path / "all")
    assert matplotlib.get_backend() == backend  # the plots did not switch the app's backend
    names = {f.name for f in files}
    pre = "strip_source--strip_target"
    expected = {f"{pre}_{x}" for x in (
        "target_to_source.txt", "target_to_source.npy", "source_to_target.txt", "source_to_target.npy",
        "fmap.npy", "fmap.txt", "source.ply", "target.ply", "landmarks.txt", "source.pp", "target.pp",
        "metrics.csv", "mean_error.png", "energy.png", "coverage.png", "smoothness.png", "session.json",
        "confidence.txt")}  # the run's confidence, which the colours show (written by the app, not an exporter)
    assert names == expected
    d = tmp_path / "all"
    fwd = read_p2p(d / f"{pre}_target_to_source.txt", T.n_file_vertices, S.n_file_vertices)
    rev = read_p2p(d / f"{pre}_source_to_target.txt", S.n_file_vertices, T.n_file_vertices)
    assert "index-base: 0" in (d / f"{pre}_target_to_source.txt").read_text()
    np.testing.assert_array_equal(fwd, S.clean_to_file[m.p2p[T.file_to_clean]])
    np.testing.assert_array_equal(np.load(d / f"{pre}_source_to_target.npy"), rev)
    assert np.load(d / f"{pre}_fmap.npy").shape == wb.controller.last.state.C.shape == (50, 50)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(d / f"{pre}_target.ply"))
    ct = ms.current_mesh().vertex_color_matrix()[:, :3]
    ms.load_new_mesh(str(d / f"{pre}_source.ply"))
    cs = ms.current_mesh().vertex_color_matrix()[:, :3]
    assert len(ct) == T.n_file_vertices and len(cs) == S.n_file_vertices
    np.testing.assert_array_equal(ct, cs[fwd])  # target shows its match's colour
    np.testing.assert_allclose(cs, window.colouring.source_colors[S.file_to_clean], atol=1 / 255 + 1e-9)  # as shown
    np.testing.assert_array_equal(read_landmarks(d / f"{pre}_landmarks.txt"), m.landmark_arrays()[0])
    rows = read_metrics_csv(d / f"{pre}_metrics.csv")
    assert len(rows) == len(wb.controller.history) == 8 and rows[-1]["k"] == 50  # 0, 30..50, 2 smooth steps
    assert read_session(d / f"{pre}_session.json").refine_params["k_max"] == 50
    # 1-based text maps from the menu's option; one exporter alone
    window.actions["one_based"].setChecked(True)
    files = wb.export_to(tmp_path / "one", ["maps"])
    assert len(files) == 4
    raw = np.loadtxt(tmp_path / "one" / f"{pre}_target_to_source.txt", dtype=np.int64)
    assert raw.min() >= 1 and "index-base: 1" in (tmp_path / "one" / f"{pre}_target_to_source.txt").read_text()
    np.testing.assert_array_equal(raw - 1, fwd)


def test_session_saved_restored_and_changed_mesh_refused(qtbot, make_window, sample_copy, tmp_path, dialogs):
    w1 = make_window()
    _open(qtbot, w1, sample_copy)
    w1.model.add_landmark(10, 20, "added")
    _run_ifm_star(qtbot, w1, k_max=45)
    wb1 = w1.workbench
    path = wb1.save_session(tmp_path / "s.json")
    p2p, lms = w1.model.p2p.copy(), w1.model.landmark_arrays()
    rows = list(wb1.controller.history)

    w2 = make_window()
    w2.workbench.open_session(path)
    qtbot.waitUntil(lambda: not w2.loading, timeout=60000)
    m2, wb2 = w2.model, w2.workbench
    np.testing.assert_array_equal(m2.p2p, p2p)
    np.testing.assert_array_equal(m2.landmark_arrays()[0], lms[0])
    assert m2.landmark_arrays()[1] == lms[1] and m2.gt is not None
    s = wb2.panel.settings()
    assert s.refiner == "ifm" and s.refine_params["samples"] == 500 and s.refine_params["k_max"] == 45
    assert wb2.plot.point_count(1) == len(rows) == 7
    files = wb2.export_to(tmp_path / "again", ["fmap"])  # C came back with the map
    assert np.load(files[0]).shape == (45, 45)
    assert "restored" in w2.status_label.text()
    # a new run continues the numbering beside the restored curve
    wb2.panel.run_button.click()
    _wait_idle(qtbot, wb2)
    assert set(wb2.plot.runs) == {1, 2}

    # change the target mesh file: the session is refused with a clear message, nothing loads
    tgt = sample_copy["target"]
    tgt.write_bytes(tgt.read_bytes() + b"\n")
    w3 = make_window()
    assert w3.workbench.open_session(path) is None
    assert not w3.loading and not w3.model.has_pair
    kind, text = dialogs.calls[-1]
    assert kind == "critical" and "strip_target.off changed since the session was saved" in text
    assert "Restore the original mesh file" in text


def test_copy_as_command_reproduces_the_map(qtbot, window, sample_copy, tmp_path):
    from PySide6.QtGui import QGuiApplication

    from corrkit.mapio import p2p_to_file_order, read_p2p

    _open(qtbot, window, sample_copy)
    _run_ifm_star(qtbot, window, k_max=50)
    wb = window.workbench
    cmd = wb.copy_command()
    assert cmd is not None and cmd == wb.last_command, window.messages[-3:]
    assert QGuiApplication.clipboard().text() == cmd
    args = shlex.split(cmd)
    assert args[:2] == ["corrkit", "match"] and "--set" in args and "samples=500" in args and "k_max=50" in args
    assert args[args.index("--refine") + 1] == "ifm" and "--landmarks" in args and "--gt" in args
    out_name = args[args.index("--out") + 1]
    # the corrkit command line parses it and routes every --set to its plugin
    from corrkit.cli import _split_sets, build_parser

    ns = build_parser().parse_args(args[1:])
    _, refine_params = _split_sets(ns.set, ns.init, ns.refine)
    assert refine_params == {"k_max": "50", "samples": "500"}
    # running it gives the app's map
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", *args[1:], "--quiet"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m = window.model
    cli_map = read_p2p(tmp_path / out_name, m.target.n_file_vertices, m.source.n_file_vertices)
    app_map = p2p_to_file_order(m.p2p, m.source, m.target)
    agree = float(np.mean(cli_map == app_map))
    assert agree > 0.99, (agree, cmd, r.stdout, r.stderr)
    # edited landmarks go to a file the command names
    m.add_landmark(11, 22, "new")
    cmd = wb.copy_command()
    lm_file = shlex.split(cmd)[shlex.split(cmd).index("--landmarks") + 1]
    assert "commands" in lm_file and len(open(lm_file).read().strip().splitlines()) == 1 + 6


def test_error_colours_follow_each_step(qtbot, window, sample_copy):
    from corrkit.evaluation import geodesic_errors, geodesic_solver, mean_geodesic_error

    _open(qtbot, window, sample_copy)
    window.set_color_mode("error")
    qtbot.waitUntil(lambda: window.colouring.errors is not None, timeout=60000)  # the loaded ground truth itself
    wb, m = window.workbench, window.model
    _choose(window, "ifm*", k_max=40)
    solver = geodesic_solver(m.source)
    for i in range(3):
        wb.panel.step_button.click()
        _wait_step(qtbot, wb, i)
        res = wb.controller.last
        ev = window.colouring.errors
        # the worker's errors colour the target at once: no geodesic task per step
        assert window.colouring.error_task is None and ev.key == (id(m.p2p), id(m.gt))
        np.testing.assert_array_equal(window.views[1].colors, ev.colors)
        # one error per ground-truth row, as corrkit.evaluation defines it; the legend, the status
        # bar and the plot's metric row show the same mean
        want = geodesic_errors(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
        np.testing.assert_allclose(ev.errors, want, rtol=1e-5, atol=1e-7)
        mean = mean_geodesic_error(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
        assert ev.mean == pytest.approx(mean, rel=1e-5)
        assert ev.mean == pytest.approx(res.metrics["mean_error"], rel=1e-9)
        assert f"mean {ev.mean:.4f} over {m.gt.n_rows} ground-truth points" in window.legend.text
        assert f"mean error {ev.mean:.4f}" in window.status_label.text()
    assert "Geodesic error" in window.legend.text


def test_mean_error_over_all_rows_when_the_steps_estimate_it(qtbot, window, sample_copy):
    """With more ground-truth sources than the per-step evaluator keeps, steps say "≈" and the
    finished run reports the mean over every row, which the error legend shows too."""
    from corrkit.evaluation import geodesic_solver, mean_geodesic_error

    _open(qtbot, window, sample_copy)
    wb, m = window.workbench, window.model
    wb.controller.evaluator_sources = 100
    _choose(window, "ifm*", k_max=35)
    wb.panel.step_button.click()
    _wait_step(qtbot, wb, 0)
    assert "mean error ≈" in window.status_label.text() and "estimate from" in window.status_label.text()
    wb.panel.resume_button.click()
    _wait_idle(qtbot, wb)
    last = wb.controller.last
    assert last.state.final and last.errors_exact and len(last.errors) == m.gt.n_rows
    solver = geodesic_solver(m.source)
    mean = mean_geodesic_error(m.p2p, m.gt.source, m.gt.target, distances=solver, area=m.source.area)
    assert last.mean_error == pytest.approx(mean, rel=1e-9)
    assert f"mean error {mean:.4f}" in window.status_label.text() and "≈" not in window.status_label.text()
    window.set_color_mode("error")
    assert window.colouring.errors is not None and window.colouring.error_task is None  # the run's values
    assert f"mean {mean:.4f} over {m.gt.n_rows} ground-truth points" in window.legend.text


def test_without_ground_truth_the_plot_shows_intrinsic_measures(qtbot, window, mesh_pair):
    from app_fixtures import open_and_wait

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    wb = window.workbench
    assert window.model.gt is None and wb.plot.shown_metric == "coverage"
    _choose(window, "zoomout", k_max=40, k_step=5)
    wb.panel.run_button.click()
    _wait_idle(qtbot, wb)
    rows = wb.controller.history
    assert len(rows) == wb.plot.point_count() == 3
    assert all(np.isnan(r["mean_error"]) and 0 < r["coverage"] <= 1 and r["smoothness"] > 0 for r in rows)
    # the steps carry the map's mean confidence, which Auto now shows (higher is better)
    assert all(0 <= r["confidence"] <= 1 for r in rows) and wb.plot.shown_metric == "confidence"
    assert "higher is better" in wb.plot.plot.getAxis("left").labelText
    lo, hi = wb.plot.plot.getViewBox().viewRange()[1]  # a fraction: never a 1e-4 wiggle filling the plot
    assert hi - lo >= 0.05 and lo >= -0.01 and hi <= 1.01
    assert not wb.plot.tabs.isTabEnabled(1)  # no CQC without ground truth
    for metric in ("coverage", "smoothness", "energy_per_k"):
        wb.plot.set_metric(metric)
        assert wb.plot.point_count() == 3
    wb.plot.set_metric("mean_error")
    assert wb.plot.point_count() == 0


def test_plot_keeps_sampled_and_dense_values_apart_with_plain_axes(qtbot, window, sample_copy):
    """IFM* computes its energy on the samples until the smooth steps, which work on every vertex:
    the two form separate series (never one joined curve), the energy is divided by k_N, the axis
    title says which way is better, and the axes show plain numbers; x = iteration works too."""
    from corrkit_app.plot_panel import AXIS_TITLES

    _open(qtbot, window, sample_copy)
    wb = window.workbench
    _choose(window, "ifm*", k_max=30, k_step=10)
    wb.panel.run_button.click()
    _wait_idle(qtbot, wb)
    rows = wb.controller.runs_rows(wb.plot.current)
    flags = [r["energy_sampled"] for r in rows]
    assert flags[0] and not flags[-1] and sum(not f for f in flags) == 2  # the two smooth steps
    plot = wb.plot
    plot.set_metric("energy_per_k")
    series = plot.series()
    assert len(series["sampled"][0]) == sum(flags) and len(series["dense"][0]) == 2
    np.testing.assert_allclose(series["dense"][1], [r["energy"] / r["k_N"] for r in rows if not r["energy_sampled"]])
    assert plot.plot.getAxis("left").labelText == AXIS_TITLES["energy_per_k"]
    # the energy per k still grows with k on many pairs: its title claims no direction
    assert "better" not in AXIS_TITLES["energy_per_k"] and "equal k" in AXIS_TITLES["energy_per_k"]
    for name in ("left", "bottom"):
        assert not plot.plot.getAxis(name).autoSIPrefix
    plot.set_x("step")
    x_dense, _ = plot.series()["dense"]
    np.testing.assert_array_equal(x_dense, [r["step"] for r in rows if not r["energy_sampled"]])
    assert plot.plot.getAxis("bottom").labelText == "iteration"
    # every other metric is computed on the dense map: one series
    plot.set_metric("coverage")
    assert len(plot.series()["sampled"][0]) == 0 and len(plot.series()["dense"][0]) == len(rows)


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
