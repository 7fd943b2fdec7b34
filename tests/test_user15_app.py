"""Findings of round 15's walk through the correction workflow on real data (docs/studies/user15.md),
each checked in the real window; each test fails without its fix."""

from __future__ import annotations

import pytest
from app_fixtures import open_and_wait
from workbench_fixtures import choose_refiner, run_small_zoomout, wait_until_idle

pytestmark = pytest.mark.gui


def _reopened_session(qtbot, make_window, mesh_pair, tmp_path):
    """A ZoomOut run on the torus pair without ground truth, saved as a session and reopened in a new window."""
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    assert w.workbench.plot.shown_metric == "confidence"
    session = w.workbench.save_session(tmp_path / "s.json")
    w2 = make_window()
    w2.workbench.open_session(session)
    qtbot.waitUntil(lambda: not w2.loading and w2.model.p2p is not None, timeout=60000)
    qtbot.wait(20)
    return w, w2


def test_a_reopened_sessions_plot_axis_names_the_curve_it_shows(qtbot, make_window, mesh_pair, tmp_path):
    # Without ground truth, Auto plots the steps' mean confidence. A reopened session drew its saved
    # run's confidence under the axis title of an empty plot: "coverage (fraction of source)".
    from corrkit_app.plot_panel import AXIS_TITLES

    _, w2 = _reopened_session(qtbot, make_window, mesh_pair, tmp_path)
    plot = w2.workbench.plot
    assert plot.point_count() == 2 and plot.shown_metric == "confidence"
    assert plot.plot.getAxis("left").labelText == AXIS_TITLES["confidence"]


def test_an_open_pair_and_a_reopened_session_say_what_comes_next(qtbot, make_window, mesh_pair, tmp_path):
    # The pipeline panel said "Open a pair, choose the methods, then Run or Step." with a pair open and
    # after a session was restored; the status bar's "Session s.json restored" was overwritten at
    # once by "Spectral precomputation done.", so nothing said the map shown was the session's.
    w, w2 = _reopened_session(qtbot, make_window, mesh_pair, tmp_path)
    w3 = make_window()
    open_and_wait(qtbot, w3, mesh_pair.source, mesh_pair.target)
    assert w3.workbench.panel.status_label.text() == "Choose the methods, then Run (F5) or Step (F6)."
    text = w2.result_label.toolTip()
    assert text.startswith("Session s.json restored") and w2.workbench.panel.status_label.text() == text


def test_a_finished_runs_last_point_carries_the_mean_error_its_result_line_gives(qtbot, window, sample_copy, tmp_path):
    # With more ground-truth sources than the per-step evaluator keeps, the steps' errors are
    # estimates and the last step's are computed at every row. The result line gave that exact mean
    # (FAUST_r 012 -> 047: "mean error 0.0248"), while the plot's last point, its caption and the
    # exported metrics kept the estimate ("mean geodesic error 0.0235").
    import csv

    from workbench_fixtures import open_sample_pair

    open_sample_pair(qtbot, window, sample_copy)
    wb = window.workbench
    wb.controller.evaluator_sources = 100
    choose_refiner(window, "ifm*", k_max=35)
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    last = wb.controller.last
    assert last.state.final and last.errors_exact
    exact = last.mean_error
    assert f"mean error {exact:.4f}" in window.result_label.toolTip()
    assert wb.controller.history[-1]["mean_error"] == pytest.approx(exact, rel=1e-9)
    _, y = wb.plot.series()["dense"]
    assert y[-1] == pytest.approx(exact, rel=1e-9)
    assert f"mean geodesic error {exact:.4g}" in wb.plot.caption.text()
    files = wb.export_to(tmp_path / "out", ["metrics"])
    with open([p for p in files if p.suffix == ".csv"][0]) as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["mean_error"]) == pytest.approx(exact, rel=1e-9)


def test_a_runs_warnings_reach_the_banner_as_a_rematchs_do(qtbot, make_window, mesh_pair, monkeypatch):
    # A ShapeWarning raised while a Run computes its initial map ("... so the pair is matched as
    # complete", FAUST_r 012 against 047 as an .xyz cloud) went to stderr, which an app user never
    # sees; the same warning from a re-match shows in the banner.
    import warnings

    import corrkit.pipeline
    from corrkit.errors import ShapeWarning

    real = corrkit.pipeline.initial_map

    def warning_initial_map(*args, **kwargs):
        warnings.warn("the pair is matched as complete (a test's note)", ShapeWarning, stacklevel=2)
        return real(*args, **kwargs)

    monkeypatch.setattr(corrkit.pipeline, "initial_map", warning_initial_map)
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    qtbot.waitUntil(lambda: "a test's note" in w.banner.text, timeout=5000)
    assert w.banner.text.startswith("Run 1, with 1 note:")
    assert ("warning", "the pair is matched as complete (a test's note)") in w.messages


def test_a_landmark_on_a_piece_dropped_at_load_is_left_out_and_said(qtbot, make_window, mesh_pair, tmp_path):
    # A landmark file's pair whose target vertex is in a tiny debris piece (dropped at load) was kept:
    # the dropped vertex stands for the nearest kept one, so the landmark silently pinned another
    # place of the target (FAUST_r 000 -> 001 with a tetrahedron added far away).
    import numpy as np
    from app_fixtures import _write_off, torus

    V, F = torus()
    n = len(V)
    debris = np.array([[5.0, 5.0, 5.0], [5.01, 5.0, 5.0], [5.0, 5.01, 5.0], [5.0, 5.0, 5.01]])
    tet = n + np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    target = tmp_path / "with_debris.off"
    _write_off(target, np.vstack([V * [1.25, 1, 1], debris]), np.vstack([F, tet]))
    lm = tmp_path / "lm.txt"
    lm.write_text(f"0 0\n100 100\n200 200\n300 {n + 1}\n")
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source.parent / "torus_src.off", target, landmarks=[lm])
    m = w.model
    assert m.target.removed[n + 1] and m.target.n_vertices == n
    assert [(lm.source, lm.target) for lm in m.landmarks] == [(0, 0), (100, 100), (200, 200)]
    assert "landmark 4 left out: its target vertex 801 is in a small piece dropped at load" in w.banner.text
    # File > Load landmarks says it too
    w.files.load_landmarks([lm])
    qtbot.wait(20)
    assert len(m.landmarks) == 3
    assert any("landmark 4 left out" in text for level, text in w.messages if level == "warning")


def _export_everything_from_the_menu(qtbot, w, folder, monkeypatch):
    """Export > Everything into ``folder``, recording the thread each exporter ran on."""
    import threading

    import corrkit.export

    threads = []
    real = corrkit.export.run_exporters

    def recording(*args, **kwargs):
        threads.append(threading.current_thread())
        return real(*args, **kwargs)

    monkeypatch.setattr(corrkit.export, "run_exporters", recording)
    monkeypatch.setattr(w.dialogs, "folder", lambda *a, **k: str(folder))
    w.actions["export_all"].trigger()
    return threads


def test_export_everything_writes_its_files_off_the_ui_thread(qtbot, make_window, mesh_pair, tmp_path, monkeypatch):
    # Export > Everything wrote 16 files on the UI thread: the window froze 2.5-3.3 s on FAUST_r
    # (matplotlib's metric plots, the PLYs) with no progress shown.
    import threading

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    folder = tmp_path / "all"
    folder.mkdir()
    threads = _export_everything_from_the_menu(qtbot, w, folder, monkeypatch)
    qtbot.waitUntil(lambda: w.status_label.text().startswith("Exported "), timeout=60000)
    assert threads and threads[0] is not threading.main_thread()
    names = sorted(p.name for p in folder.iterdir())
    m = w.model
    assert f"{m.source.name}--{m.target.name}_target_to_source.txt" in names
    assert f"{m.source.name}--{m.target.name}_confidence.txt" in names
    assert w.status_label.text() == f"Exported {len(names)} files to {folder}."


def test_a_full_disk_during_a_background_export_is_an_error_and_leaves_no_file(qtbot, make_window, mesh_pair, dialogs,
                                                                               tmp_path, monkeypatch):
    import os

    import corrkit.atomicio as atomicio

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)

    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    monkeypatch.setattr(atomicio._Pending, "open_fd", lambda self: os.open("/dev/full", os.O_WRONLY))
    folder = tmp_path / "full"
    folder.mkdir()
    _export_everything_from_the_menu(qtbot, w, folder, monkeypatch)
    qtbot.waitUntil(lambda: "critical" in dialogs.kinds(), timeout=60000)
    assert "the disk is full" in dialogs.calls[-1][1]
    qtbot.wait(50)
    assert list(folder.iterdir()) == [] and not w.status_label.text().startswith("Exported ")


def test_a_one_based_map_file_can_be_read_in_the_app(qtbot, make_window, mesh_pair, dialogs, tmp_path):
    # A 1-based map file (one source index per target vertex, MATLAB-style) was refused with "Check
    # the map's index base (0- or 1-based)", and the app had no way to read it as 1-based. Now it
    # asks, as it does for a landmark file.
    import numpy as np
    from PySide6.QtWidgets import QMessageBox

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    m = w.model
    one = tmp_path / "map_1based.txt"
    np.savetxt(one, mesh_pair.perm + 1, fmt="%d")  # the exact map, 1-based, no header
    dialogs.answers = [QMessageBox.StandardButton.Yes]
    w.files.load_map(one)
    assert dialogs.kinds() == ["question"] and "looks 1-based" in dialogs.calls[0][1]
    np.testing.assert_array_equal(m.source.to_file_indices(m.p2p)[m.target.file_to_clean], mesh_pair.perm)
    assert "read as 1-based" in w.status_label.text()
    # declined: the error, and the map stays
    shown = m.p2p
    dialogs.calls.clear()
    dialogs.answers = [QMessageBox.StandardButton.No]
    w.files.load_map(one)
    assert dialogs.kinds() == ["question", "critical"] and m.p2p is shown
    # a map that is simply out of range is refused without a question
    dialogs.calls.clear()
    bad = tmp_path / "map_bad.txt"
    values = mesh_pair.perm.copy()
    values[10] = len(values) + 7
    np.savetxt(bad, values, fmt="%d")
    w.files.load_map(bad)
    assert dialogs.kinds() == ["critical"] and m.p2p is shown


def test_opening_a_point_cloud_estimates_its_normals_off_the_ui_thread(qtbot, make_window, mesh_pair, tmp_path,
                                                                     monkeypatch):
    # The views draw a cloud with its normals, which the UI thread estimated when the pair was shown
    # (an oriented PCA over the cloud): the window froze 1.2-4 s opening FAUST_r 012 against 047 as
    # an .xyz cloud of 5,001 points, and again reopening its session.
    import threading

    import numpy as np

    import corrkit.orientation

    threads = []
    real = corrkit.orientation.estimate_normals

    def recording(*args, **kwargs):
        threads.append(threading.current_thread())
        return real(*args, **kwargs)

    monkeypatch.setattr(corrkit.orientation, "estimate_normals", recording)
    from app_fixtures import torus

    cloud = tmp_path / "cloud.xyz"
    np.savetxt(cloud, torus()[0] * [1.25, 1, 1], fmt="%.7f")
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, cloud)
    assert w.model.target.is_point_cloud and w.views[1].is_point_cloud
    assert threads and all(t is not threading.main_thread() for t in threads)


def _grid(n: int, half: float, z: float) -> tuple:
    """An n x n vertex grid square of half-width ``half`` in the plane at height ``z``, facing +z."""
    import numpy as np

    u = np.linspace(-half, half, n)
    xx, yy = np.meshgrid(u, u, indexing="ij")
    V = np.stack([xx.ravel(), yy.ravel(), np.full(n * n, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
    F = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return V, F


def test_a_suggestion_is_framed_from_where_its_marker_is_not_hidden(qtbot, make_window):
    # The first suggestion on FAUST_r 000 -> 001 (target vertex 3922, the flank under the hanging
    # arm) was framed along its normal, from where the arm hides it: neither its "?" marker nor the
    # source's region could be seen, and nothing said where to click. A plate with a small plate
    # floating above its centre stands in for the flank and the arm.
    import numpy as np

    from corrkit.suggest import RADIUS

    plate, pf = _grid(21, 0.5, 0.0)
    cover, cf = _grid(7, 0.12, 0.18)
    V = np.vstack([plate, cover])
    F = np.vstack([pf, cf + len(plate)])
    w = make_window()
    view = w.views[1]
    view.set_shape(V, F, np.full((len(V), 3), 0.7))
    view.set_home_rotation(np.diag([1.0, -1.0, -1.0]))  # looking down -z at the plates, +y up
    centre = int(np.argmin(np.linalg.norm(plate, axis=1)))
    area = 1.0
    view.frame_region(centre, RADIUS * np.sqrt(area))
    assert view.camera.eye[2] > 0  # in front of the plate, where the marker and its surroundings are
    assert centre in set(view.visible_vertices().tolist())


def test_closing_with_one_unsaved_landmark_asks_in_the_singular(qtbot, make_window, mesh_pair, dialogs):
    # "1 landmarks have unsaved changes. Save them before closing?"
    from PySide6.QtWidgets import QMessageBox

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    w.model.add_landmark(0, 0)
    dialogs.answers = [QMessageBox.StandardButton.Discard]
    w.close()
    assert dialogs.calls[-1] == ("question", "1 landmark has unsaved changes. Save it before closing?")
