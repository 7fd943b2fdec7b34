"""The workbench's outputs with real widgets: the export menu (every file, read back), sessions
saved, restored and refused for a changed mesh, and "Copy as command" reproducing the map.

Runs use IFM* (``ifm`` with ``samples=500``) on a copy of the bundled sample pair.
"""

from __future__ import annotations

import shlex
import subprocess
import sys

import numpy as np
import pytest
from workbench_fixtures import open_sample_pair, run_ifm_star, wait_until_idle

pytestmark = [pytest.mark.gui, pytest.mark.usefixtures("warm_sample_cache")]  # (the tests are about the window)


def test_export_menu_writes_every_file_and_they_read_back(qtbot, window, sample_copy, tmp_path):
    import pymeshlab

    from corrkit.export import read_metrics_csv, read_session
    from corrkit.landmarks import read_landmarks
    from corrkit.mapio import read_p2p

    open_sample_pair(qtbot, window, sample_copy)
    run_ifm_star(qtbot, window, k_max=50)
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
    open_sample_pair(qtbot, w1, sample_copy)
    w1.model.add_landmark(10, 20, "added")
    run_ifm_star(qtbot, w1, k_max=45)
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
    wait_until_idle(qtbot, wb2)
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

    open_sample_pair(qtbot, window, sample_copy)
    run_ifm_star(qtbot, window, k_max=50)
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
