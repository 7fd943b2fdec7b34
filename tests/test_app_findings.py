"""Findings from using the app as a new user would: load notes in one banner, Run continues a
paused run, one eigensolver at a time, what an autosave restores, ground truth that cannot belong
to the mesh, the run's result kept in the status bar, the Help page of controls, and the views
filling their panes at two window sizes."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from app_fixtures import ARTIFACTS, _write_off, open_and_wait, torus

pytestmark = pytest.mark.gui


@pytest.fixture
def non_manifold_pair(tmp_path):
    """Two tori, each with one extra triangle on an existing edge (a non-manifold edge)."""
    V, F = torus()
    out = []
    for name, shift in (("nm_src.off", 0.0), ("nm_tgt.off", 0.1)):
        a, b = F[0, 0], F[0, 1]
        V2 = np.vstack([V + shift, (V[a] + V[b]) / 2 + [0.0, 0.0, 0.3]])
        F2 = np.vstack([F, [[a, b, len(V)]]])
        _write_off(tmp_path / name, V2, F2)
        out.append(tmp_path / name)
    return out


def test_load_notes_are_one_non_modal_banner(qtbot, window, non_manifold_pair, mesh_pair, dialogs):
    open_and_wait(qtbot, window, *non_manifold_pair)
    assert window.model.has_pair
    assert "warning" not in dialogs.kinds() and "critical" not in dialogs.kinds()  # no modal dialog
    banner = window.banner
    assert banner.isVisible() and banner.level == "warning"
    # the same note of both files is one note naming both (round 17)
    assert len(banner.lines) == 1 and "non-manifold" in banner.lines[0]
    assert "nm_src.off, nm_tgt.off:" in banner.text and "/" not in banner.lines[0].split(":")[0]
    assert [lvl for lvl, _ in window.messages].count("warning") == 2  # kept for the record
    # the window stays usable with the banner up; a clean load replaces it (one banner per load)
    window.interaction.explore(1, 3)
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    assert not banner.isVisible()
    banner.show_messages("info", "x", ["y"])
    banner.close_button.click()
    assert not banner.isVisible()


def test_vts_that_cannot_belong_to_the_mesh_is_refused(qtbot, window, mesh_pair, tmp_path, dialogs):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    before = window.model.gt
    sv, tv = tmp_path / "other_src.vts", tmp_path / "other_tgt.vts"
    np.savetxt(sv, np.arange(1, 101), fmt="%d")
    np.savetxt(tv, np.r_[np.arange(1, 100), 6890], fmt="%d")  # a FAUST-sized index on an 800-vertex mesh
    window.files.load_ground_truth([sv, tv])
    kind, text = dialogs.calls[-1]
    assert kind == "critical" and "other_tgt.vts" in text
    assert "cannot belong to the loaded target mesh" in text and "line 100" in text and "800 vertices" in text
    assert window.model.gt is before  # nothing changed


def test_run_continues_a_stepped_or_paused_run(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    wb, acts = window.workbench, window.actions
    panel = wb.panel
    assert panel.refiner_chooser.select("zoomout")
    c = panel.refiner_chooser.current()
    c.form.set_values({**c.overrides, "k_max": 40, "k_step": 5})
    acts["step"].trigger()
    qtbot.waitUntil(lambda: wb.controller.last is not None, timeout=60000)
    qtbot.waitUntil(lambda: wb.controller.mode == "paused", timeout=10000)
    assert acts["run"].isEnabled() and panel.run_button.isEnabled()
    run_id = wb.controller.active.run_id
    acts["run"].trigger()  # F5: the same run goes on to the end
    qtbot.waitUntil(lambda: wb.idle, timeout=120000)
    last = wb.controller.last
    rows = wb.controller.runs_rows(run_id)
    assert last.run_id == run_id and last.state.final and [r["k"] for r in rows] == [30, 35, 40]


def test_step_during_the_eigenbasis_precomputation_starts_no_second_solver(qtbot, make_window, mesh_pair,
                                                                          monkeypatch):
    from corrkit_app import spectral_worker

    gate = threading.Event()
    children = []
    real_popen = spectral_worker.subprocess.Popen

    def popen(args, **kw):  # each eigensolver child, held until the gate opens
        children.append(list(args))
        gate.wait(60)
        return real_popen(args, **kw)

    monkeypatch.setattr(spectral_worker.subprocess, "Popen", popen)
    w = make_window(eigen_k=100)
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    qtbot.waitUntil(lambda: len(children) == 1, timeout=20000)  # the loader's precomputation
    wb = w.workbench
    assert wb.panel.refiner_chooser.select("zoomout")
    c = wb.panel.refiner_chooser.current()
    c.form.set_values({**c.overrides, "k_max": 30, "k_step": 10})
    from corrkit_app.run_settings import eigenpairs_needed

    assert eigenpairs_needed(wb.panel.settings()) <= 100
    wb.step()
    qtbot.waitUntil(lambda: "waiting for the eigenbasis precomputation" in w.status_label.text(), timeout=20000)
    qtbot.wait(300)
    assert len(children) == 1 and wb.controller.last is None
    gate.set()
    qtbot.waitUntil(lambda: wb.controller.last is not None, timeout=120000)
    assert len(children) == 1  # the run used the precomputed eigenbases
    assert w.model.source.eigenpairs_in_memory >= 100


def test_autosave_restore_is_announced_and_not_in_landmark_mode(qtbot, make_window, mesh_pair):
    w1 = make_window()
    open_and_wait(qtbot, w1, mesh_pair.source, mesh_pair.target)
    w1.model.set_landmarks(np.array([(4, 9), (100, 200)]), ["a", "b"])
    w1.actions["landmark_mode"].setChecked(True)
    w1.actions["mode_plain"].trigger()
    w1.write_autosave()
    w1.interactive = False
    w1.close()
    w2 = make_window()
    open_and_wait(qtbot, w2, mesh_pair.source, mesh_pair.target)
    assert len(w2.model.landmarks) == 2
    assert not w2.interaction.landmark_mode and not w2.actions["landmark_mode"].isChecked()
    b = w2.banner
    assert b.isVisible() and b.level == "info"
    assert "Restored from the autosave of" in b.text and "2 unsaved landmarks" in b.text
    assert "the cameras" in b.text and "plain colours" in b.text and "Landmark mode is off" in b.text


def test_status_bar_keeps_the_runs_result_line(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    wb = window.workbench
    assert wb.panel.refiner_chooser.select("zoomout")
    c = wb.panel.refiner_chooser.current()
    c.form.set_values({**c.overrides, "k_max": 40, "k_step": 10})
    wb.run()
    qtbot.waitUntil(lambda: wb.idle and wb.controller.last is not None, timeout=120000)
    result = window.result_label.toolTip()
    assert result.startswith("Run 1 finished") and "mean error" in result and window.result_label.isVisible()
    window.interaction.explore(1, 7)  # another message takes the left side; the result stays
    assert "Picked" in window.status_label.text() and window.result_label.toolTip() == result


def test_help_lists_every_control_from_the_action_table(qtbot, window):
    from corrkit_app.main_window import KEY_CONTROLS
    from corrkit_app.view_mouse import MOUSE_CONTROLS

    window.actions["help_controls"].trigger()
    dlg = window.help.dialog
    assert dlg.isVisible() and not dlg.isModal()
    text = window.help.browser.toPlainText()
    rows = window.actions.shortcut_rows()
    assert len(rows) > 15
    for entry, key, _ in rows:
        assert key in text and entry in text, (entry, key)
    for gesture, effect in MOUSE_CONTROLS:
        assert gesture in text and effect in text
    for _, key, _ in KEY_CONTROLS:
        assert key in text
    assert window.actions["help_controls"].shortcut().toString() == "F1"
    dlg.close()


def _shape_box(view) -> tuple[float, float]:
    """Fraction of the view's width and height covered by the shape in its last frame."""
    img = view.frame
    ys, xs = np.nonzero(img.min(axis=2) < 235)
    h, w = img.shape[:2]
    return (xs.max() - xs.min() + 1) / w, (ys.max() - ys.min() + 1) / h


@pytest.mark.parametrize("size", [(1600, 900), (1000, 650)])
def test_views_fill_their_panes_and_nothing_overlaps(qtbot, window, size):
    """The shape's bounding box in the grabbed pixels spans most of its pane, at two window sizes and
    after resizing; the toolbar's buttons all show; clicks still pick the vertex under the cursor."""
    from app_fixtures import click_vertex, front_vertex

    from corrkit.samples import sample_pair

    files = sample_pair()
    window.resize(*size)
    open_and_wait(qtbot, window, files["source"], files["target"], map=files["gt"])
    window.render_all()
    for view in window.views:
        assert view.frame.shape[:2] == (view.device_size()[1], view.device_size()[0])
        fw, fh = _shape_box(view)
        assert max(fw, fh) > 0.8 and min(fw, fh) > 0.2, (size, fw, fh)
    grab = window.grab()
    ARTIFACTS.mkdir(exist_ok=True)
    grab.save(str(ARTIFACTS / f"app_window_{size[0]}x{size[1]}.png"))
    # the toolbar: every button visible inside the window, none hidden in the overflow menu
    bar = window.actions.toolbar
    for a in bar.actions():
        if not a.isSeparator():
            wdg = bar.widgetForAction(a)
            assert wdg is not None and wdg.isVisible(), a.text()
            assert wdg.geometry().right() <= bar.width(), a.text()
    # view titles: the title and the vertex count do not overlap the Reset button
    for view in window.views:
        assert view.reset_button.geometry().top() >= 20
    # a resize: the views follow and the shapes still fill them
    window.resize(size[0] - 250, size[1] - 120)

    def frames_follow_the_views() -> bool:
        # on a loaded machine the layout's resize events can arrive after the first check
        if any(v.resizing for v in window.views):
            return False
        window.render_all()
        return all(v.frame.shape[:2] == (v.device_size()[1], v.device_size()[0]) for v in window.views)

    qtbot.waitUntil(frames_follow_the_views, timeout=10000)
    for view in window.views:
        w, h = view.device_size()
        assert view.frame.shape[:2] == (h, w) and view.camera.width == w and view.camera.height == h
        fw, fh = _shape_box(view)
        assert max(fw, fh) > 0.8, (fw, fh)
    # picking stays exact after the resize
    tv = window.views[1]
    j = front_vertex(tv)
    click_vertex(qtbot, tv, j)
    assert window.interaction.pick is not None and window.interaction.pick.target == j
