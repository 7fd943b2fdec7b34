"""The main window with real widgets: loading, picking, landmarks, files, cameras, autosave."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import ARTIFACTS, click_vertex, front_vertex, open_and_wait

pytestmark = pytest.mark.gui


def test_load_pair_shows_both_shapes(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    m = window.model
    assert m.has_pair and m.source.n_vertices == 800 and m.target.n_vertices == 800
    window.render_all()
    for view in window.views:
        img = view.frame
        w, h = view.device_size()
        assert img is not None and img.shape == (h, w, 3)  # the frame is the widget's own size
        assert (img.min(axis=2) < 200).mean() > 0.05  # the shape covers part of the frame
    assert "Loaded" in window.status_label.text()


def test_pick_target_marks_mapped_source_vertex(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    tv = window.views[1]
    j = front_vertex(tv)
    click_vertex(qtbot, tv, j)
    s, t, side = window.interaction.pick
    assert side == 1 and t == j
    assert s == int(window.model.display_map[j]) == int(mesh_pair.perm[j])
    assert f"target vertex {j}" in window.status_label.text()
    qtbot.waitUntil(lambda: window.interaction.pick_error is not None, timeout=20000)
    assert window.interaction.pick_error == pytest.approx(0.0, abs=1e-9)  # the map is the ground truth
    assert "geodesic error 0.0000" in window.status_label.text()


def test_pick_source_marks_its_preimage(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    sv = window.views[0]
    i = front_vertex(sv)
    click_vertex(qtbot, sv, i)
    s, t, side = window.interaction.pick
    assert side == 0 and s == i
    assert int(window.model.display_map[t]) == i  # a bijection: the preimage maps back exactly
    assert t == int(np.flatnonzero(mesh_pair.perm == i)[0])


def _two_front_vertices(view):
    """Two distinct pickable vertices (the centre one and another one)."""
    from app_fixtures import front_vertex

    a = front_vertex(view)
    cand = view.visible_vertices()
    px, _ = view.camera.project(view.vertices[cand])
    pa, _ = view.camera.project(view.vertices[[a]])
    far = np.argsort(-np.linalg.norm(px - pa, axis=1))
    offsets = [(0, 0), (-2, 0), (2, 0), (0, -2), (0, 2)]
    for k in np.argsort(np.linalg.norm(px - pa - 60, axis=1)):
        v = int(cand[k])
        if v != a and all(view.pick_pixel(px[k, 0] + dx, px[k, 1] + dy) == v for dx, dy in offsets):
            return a, v
    raise AssertionError(f"no second vertex found ({len(far)} candidates)")


def _pickable_other(view, exclude):
    """A vertex that clicks pick reliably and whose marker does not cover a vertex of ``exclude``."""
    cand = view.visible_vertices()
    px, _ = view.camera.project(view.vertices[cand])
    for v, p in zip(cand, px, strict=True):
        if min(np.linalg.norm(view.vertices[v] - view.vertices[list(exclude)], axis=1)) <= 2 * view.marker_radius:
            continue
        if all(view.pick_pixel(p[0] + d, p[1] + e) == v for d, e in ((0, 0), (2, 0), (-2, 0), (0, 2), (0, -2))):
            return int(v)
    raise AssertionError("no pickable vertex")


def _add_by_clicks(qtbot, window, s, t):
    click_vertex(qtbot, window.views[0], s)
    assert window.interaction.pending[:2] == (0, s)
    click_vertex(qtbot, window.views[1], t)
    assert window.interaction.pending is None


def test_landmarks_add_rename_move_delete_with_undo(qtbot, window, mesh_pair):
    from PySide6.QtCore import Qt

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    m = window.model
    window.actions["landmark_mode"].setChecked(True)
    s1, s2 = _two_front_vertices(window.views[0])
    t1, t2 = _two_front_vertices(window.views[1])
    _add_by_clicks(qtbot, window, s1, t1)
    _add_by_clicks(qtbot, window, s2, t2)
    assert [(lm.source, lm.target, lm.name) for lm in m.landmarks] == [(s1, t1, "1"), (s2, t2, "2")]
    assert m.dirty and window.windowTitle().endswith("*")
    table = window.landmark_panel.table
    assert table.rowCount() == 2 and table.item(1, 1).text() == str(s2) and table.item(1, 2).text() == str(t2)

    # A vertex cannot hold two landmarks: refused with a dialog, nothing changes.
    _add_by_clicks(qtbot, window, _pickable_other(window.views[0], (s1, s2)), t2)
    assert len(m.landmarks) == 2 and "already holds landmark" in window.status_label.text()

    # Rename by editing the table cell.
    table.item(0, 0).setText("nose")
    assert m.landmarks[0].name == "nose"
    table.item(1, 0).setText("nose")  # duplicate: refused, table restored
    assert m.landmarks[1].name == "2" and table.item(1, 0).text() == "2"

    # Select row 1 and move its target side by re-picking.
    table.selectRow(1)
    assert m.selected_uid == m.landmarks[1].uid
    window.landmark_panel.move_target.click()
    assert window.landmark_panel.move_side() == 1
    tv = window.views[1]
    new_t = _pickable_other(tv, (t1, t2))
    click_vertex(qtbot, tv, new_t)
    assert m.landmarks[1].target == new_t and window.landmark_panel.move_side() is None

    # Delete with the Delete action.
    table.selectRow(0)
    window.actions["delete"].trigger()
    assert [lm.name for lm in m.landmarks] == ["2"]

    # Undo everything step by step, then redo.
    stack = m.undo_stack
    stack.undo()  # delete
    assert [lm.name for lm in m.landmarks] == ["nose", "2"]
    stack.undo()  # move
    assert m.landmarks[1].target == t2
    stack.undo()  # rename
    assert m.landmarks[0].name == "1"
    stack.undo()
    stack.undo()
    assert m.landmarks == [] and not m.dirty
    for _ in range(5):
        stack.redo()
    assert [(lm.source, lm.target, lm.name) for lm in m.landmarks] == [(s2, new_t, "2")]
    # Keyboard: Ctrl+Z goes through the window's undo action.
    qtbot.keyClick(window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert [lm.name for lm in m.landmarks] == ["nose", "2"]


def _set_landmarks(window, pairs, names):
    window.model.set_landmarks(np.array(pairs), names)


def test_save_and_reload_txt_and_pp(qtbot, window, mesh_pair, tmp_path):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    m = window.model
    pairs = [(0, int(np.flatnonzero(mesh_pair.perm == 0)[0])), (150, 7), (799, 400)]
    _set_landmarks(window, pairs, ["tip", "ring", "last one"])
    assert m.dirty
    txt = tmp_path / "lm.txt"
    assert window.files.save_landmarks(txt)
    assert not m.dirty and m.landmark_path == txt
    header = txt.read_text().splitlines()[0]
    assert "0-based" in header
    sp, tp = tmp_path / "src.pp", tmp_path / "tgt.pp"
    assert window.files.save_landmarks_pp(sp, tp)

    _set_landmarks(window, [(5, 5)], ["x"])
    window.files.load_landmarks([txt])
    assert [(lm.source, lm.target, lm.name) for lm in m.landmarks] == [
        (a, b, n) for (a, b), n in zip(pairs, ["tip", "ring", "last one"], strict=True)
    ]
    assert not m.dirty
    _set_landmarks(window, [(5, 5)], ["x"])
    window.files.load_landmarks([tp, sp])  # order does not matter: the files name their meshes
    assert [(lm.source, lm.target, lm.name) for lm in m.landmarks] == [
        (a, b, n) for (a, b), n in zip(pairs, ["tip", "ring", "last one"], strict=True)
    ]
    m.undo_stack.undo()
    assert [(lm.source, lm.target) for lm in m.landmarks] == [(5, 5)]


def test_pp_far_points_warn(qtbot, window, mesh_pair, tmp_path, dialogs):
    from corrkit.pickpoints import write_pp

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    V = window.model.source.vertices
    Vt = window.model.target.vertices
    write_pp(tmp_path / "a.pp", ["p", "q"], np.array([V[3], V[10] + [0, 0, 5.0]]), mesh_file=mesh_pair.source)
    write_pp(tmp_path / "b.pp", ["q", "p"], np.array([Vt[20], Vt[30]]), mesh_file=mesh_pair.target)
    window.files.load_landmarks([tmp_path / "a.pp", tmp_path / "b.pp"])
    assert [(lm.source, lm.target, lm.name) for lm in window.model.landmarks][0] == (3, 30, "p")
    assert window.model.landmarks[1].target == 20
    assert "warning" in dialogs.kinds() and "far from mesh" in dialogs.calls[-1][1]


def test_linked_cameras_follow_each_other(qtbot, window, mesh_pair):
    from PySide6.QtCore import QPoint, Qt

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    sv, tv = window.views
    assert window.actions["link"].isChecked()
    c = sv.rect().center()
    qtbot.mousePress(sv, Qt.MouseButton.LeftButton, pos=c)
    for k in range(1, 6):
        qtbot.mouseMove(sv, QPoint(c.x() + 20 * k, c.y() + 5 * k))
    qtbot.mouseRelease(sv, Qt.MouseButton.LeftButton, pos=QPoint(c.x() + 100, c.y() + 25))
    assert not np.allclose(sv.camera.R, sv.camera.home_R)
    np.testing.assert_allclose(tv.camera.R, sv.camera.R, atol=1e-12)
    assert window.interaction.pick is None  # a drag is not a click
    # Wheel zoom on the target zooms the source by the same factor.
    before = sv.camera.distance
    qtbot.wheel = None
    from PySide6.QtCore import QPointF
    from PySide6.QtGui import QWheelEvent

    ev = QWheelEvent(
        QPointF(c),
        QPointF(tv.mapToGlobal(c)),
        QPoint(0, 0),
        QPoint(0, 240),
        Qt.MouseButton.NoButton,
        Qt.KeyboardModifier.NoModifier,
        Qt.ScrollPhase.NoScrollPhase,
        False,
    )
    tv.wheelEvent(ev)
    assert sv.camera.distance < before
    # each view zooms relative to its own home fit (which depends on the shape and the pane's aspect)
    assert sv.camera.zoom_factor < 1
    assert sv.camera.zoom_factor == pytest.approx(tv.camera.zoom_factor)

    # Unlinked: the other view stays.
    window.actions["link"].setChecked(False)
    R_t = tv.camera.R.copy()
    sv.camera.orbit(50, 0)
    sv.cameraChanged.emit()
    np.testing.assert_allclose(tv.camera.R, R_t, atol=1e-12)
    # Reset one view.
    sv.reset_button.click()
    np.testing.assert_allclose(sv.camera.R, sv.camera.home_R, atol=1e-12)
    # Re-linking aligns the target with the source.
    window.actions["link"].setChecked(True)
    np.testing.assert_allclose(tv.camera.R, sv.camera.R, atol=1e-12)
    # Rendering is coalesced: many camera changes, one frame.
    n0 = len(sv.frame_times)
    for _ in range(20):
        sv.camera.orbit(3, 1)
        sv.request_render()
    qtbot.waitUntil(lambda: not sv.pending, timeout=5000)
    assert len(sv.frame_times) - n0 <= 2


def test_bad_file_gives_dialog_and_keeps_session(qtbot, window, mesh_pair, tmp_path, dialogs):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    _set_landmarks(window, [(1, 2)], ["keep me"])
    bad = tmp_path / "broken.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 nope\n")
    open_and_wait(qtbot, window, bad, mesh_pair.target)
    assert dialogs.kinds()[-1] == "critical"
    assert "broken.off" in dialogs.calls[-1][1]
    m = window.model
    assert m.has_pair and m.source.path == mesh_pair.source and [lm.name for lm in m.landmarks] == ["keep me"]
    # A missing file, a wrong map and a bad landmark file: each a dialog, nothing lost.
    open_and_wait(qtbot, window, tmp_path / "missing.ply", mesh_pair.target)
    assert "not found" in dialogs.calls[-1][1]
    short_map = tmp_path / "short.txt"
    short_map.write_text("1\n2\n3\n")
    window.files.load_map(short_map)
    assert "800 vertices" in dialogs.calls[-1][1] and m.display_map is not None
    lm_bad = tmp_path / "lm.txt"
    lm_bad.write_text("1 2 3\n")
    window.files.load_landmarks([lm_bad])
    assert "line 1 has 3 columns" in dialogs.calls[-1][1]
    window.files.handle_dropped([tmp_path / "thing.xyz"])
    assert "unknown file type" in dialogs.calls[-1][1]
    assert [lm.name for lm in m.landmarks] == ["keep me"]


def test_autosave_restores_landmarks_and_view(qtbot, make_window, mesh_pair, dialogs):
    from PySide6.QtWidgets import QMessageBox

    w1 = make_window()
    open_and_wait(qtbot, w1, mesh_pair.source, mesh_pair.target)
    _set_landmarks(w1, [(4, 9), (100, 200)], ["a", "b"])
    w1.actions["wire"].setChecked(True)
    w1.views[0].camera.orbit(120, 40)
    w1.views[0].camera.zoom(2)
    w1.views[0].cameraChanged.emit()
    qtbot.waitUntil(lambda: w1.autosave_file().exists(), timeout=5000)  # debounced autosave
    w1.write_autosave()
    R = w1.views[0].camera.R.copy()
    # Simulate a crash: the window goes away without the close dialog.
    w1.interactive = False
    w1.close()
    assert "question" not in dialogs.kinds()

    w2 = make_window()
    open_and_wait(qtbot, w2, mesh_pair.source, mesh_pair.target)
    m = w2.model
    assert [(lm.source, lm.target, lm.name) for lm in m.landmarks] == [(4, 9, "a"), (100, 200, "b")]
    assert m.dirty  # still unsaved
    assert w2.actions["wire"].isChecked()
    np.testing.assert_allclose(w2.views[0].camera.R, R, atol=1e-9)
    np.testing.assert_allclose(w2.views[1].camera.R, R, atol=1e-9)
    # Closing with unsaved landmarks asks; Cancel keeps the window open.
    dialogs.answers = [QMessageBox.StandardButton.Cancel]
    assert not w2.close()
    assert w2.isVisible() and dialogs.kinds()[-1] == "question"
    # Discard: closes, and the next session starts from the last saved state (none).
    dialogs.answers = [QMessageBox.StandardButton.Discard]
    assert w2.close()
    w3 = make_window()
    open_and_wait(qtbot, w3, mesh_pair.source, mesh_pair.target)
    assert w3.model.landmarks == [] and not w3.model.dirty


def test_autosave_asks_when_a_landmark_file_is_given(qtbot, make_window, mesh_pair, dialogs, tmp_path):
    from PySide6.QtWidgets import QMessageBox

    lm = tmp_path / "given.txt"
    lm.write_text("1 1\n2 2\n")
    w1 = make_window()
    open_and_wait(qtbot, w1, mesh_pair.source, mesh_pair.target, landmarks=[lm])
    assert len(w1.model.landmarks) == 2 and not w1.model.dirty
    _set_landmarks(w1, [(7, 7)], ["edited"])
    w1.write_autosave()
    w1.interactive = False
    w1.close()
    w2 = make_window()
    dialogs.answers = [QMessageBox.StandardButton.Yes]
    open_and_wait(qtbot, w2, mesh_pair.source, mesh_pair.target, landmarks=[lm])
    assert dialogs.kinds()[-1] == "question" and "unsaved landmarks" in dialogs.calls[-1][1]
    assert [lm.name for lm in w2.model.landmarks] == ["edited"] and w2.model.dirty


def test_error_colours_with_vts_ground_truth(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, map=mesh_pair.gt)
    window.files.load_ground_truth(list(mesh_pair.vts))
    gt = window.model.gt
    assert gt.dense is None and len(gt.target) == len(range(0, 800, 3))
    window.set_color_mode("error")
    qtbot.waitUntil(lambda: window.colouring.errors is not None, timeout=30000)
    ev = window.colouring.errors
    assert ev.mean == pytest.approx(0.0, abs=1e-9) and ev.count == len(gt.target)
    # A wrong map: shift every target vertex's match to another vertex.
    wrong = np.roll(window.model.p2p, 1)
    window.model.set_map(wrong, "rolled")
    qtbot.waitUntil(lambda: window.colouring.errors is not None, timeout=30000)
    assert window.colouring.errors.mean > 0.01
    assert "Geodesic error" in window.legend.text
    # Picking a target vertex without ground truth says so.
    j = next(v for v in range(800) if v % 3 != 0)
    window.interaction.explore(1, j)
    assert "no ground truth at this target vertex" in window.status_label.text()


def test_drop_two_meshes_opens_them(qtbot, window, mesh_pair):
    from PySide6.QtCore import QMimeData, QPointF, Qt, QUrl
    from PySide6.QtGui import QDropEvent

    mime = QMimeData()
    mime.setUrls(
        [
            QUrl.fromLocalFile(str(mesh_pair.source)),
            QUrl.fromLocalFile(str(mesh_pair.target)),
            QUrl.fromLocalFile(str(mesh_pair.gt)),
        ]
    )
    ev = QDropEvent(
        QPointF(50, 50), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier
    )
    window.dropEvent(ev)
    qtbot.waitUntil(lambda: not window.loading, timeout=30000)
    assert window.model.has_pair and window.model.map_label == "torus_gt.txt"


def test_cancel_loading_keeps_previous_session(qtbot, window, mesh_pair, monkeypatch):
    import threading

    import corrkit.shape

    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    gate = threading.Event()
    real = corrkit.shape.Shape.load.__func__

    def slow(cls, path, **kw):
        gate.wait(10)
        return real(cls, path, **kw)

    monkeypatch.setattr(corrkit.shape.Shape, "load", classmethod(slow))
    window.open_pair(mesh_pair.target, mesh_pair.source)
    assert window.loading and window.cancel_button.isVisible()
    window.cancel_button.click()
    assert not window.loading and window.status_label.text() == "Cancelled."
    gate.set()
    qtbot.wait(300)
    assert window.model.source.path == mesh_pair.source  # the cancelled load was dropped


def _screen_colours(img, window, side, vertices):
    """RGB in [0, 1] of the screenshot ``img`` (a grab of the central widget) where each vertex is drawn."""
    view, central = window.views[side], window.centralWidget()
    out = []
    for v in vertices:
        p = view.mapTo(central, view.vertex_widget_pos(int(v)).toPoint())
        c = img.pixelColor(p)
        out.append((c.redF(), c.greenF(), c.blueF()))
    return np.array(out)


def _facing(view, vertices, limit=0.6):
    """Whether each vertex's normal faces the camera (not on the silhouette, where neighbouring
    triangles can hide what is drawn at the vertex)."""
    V, F = view.vertices, view.picker.faces
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    vn = np.zeros_like(V)
    np.add.at(vn, F.ravel(), np.repeat(normals, 3, axis=0))
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    return np.abs(vn[np.asarray(vertices)] @ view.camera.R[2]) > limit


def _sample_vertices(window, side, avoid, n=150):
    """Visible vertices facing the camera, away from markers and their labels."""
    view = window.views[side]
    cand = view.visible_vertices()
    px, _ = view.camera.project(view.vertices[cand])
    keep = np.ones(len(cand), bool)
    for v in avoid:
        q, _ = view.camera.project(view.vertices[[v]])
        keep &= np.linalg.norm(px - q[0], axis=1) > 40
    cand = cand[keep & _facing(view, cand)]
    assert len(cand) > 50
    return np.random.default_rng(side).choice(cand, size=min(n, len(cand)), replace=False)


@pytest.mark.parametrize("size", [(1300, 700), (1000, 650)])
def test_screenshot_saved(qtbot, window, mesh_pair, size):
    """Writes tests/artifacts/app_screenshot_WxH.png; its pixels show each target point in the colour
    of its true source point (from the fixture's permutation, not from the app's map)."""
    from app_fixtures import torus
    from PySide6.QtGui import QImage

    from corrkit.export import position_colors

    window.resize(*size)
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    m = window.model
    assert (m.source.clean_to_file == np.arange(800)).all() and (m.target.clean_to_file == np.arange(800)).all()
    inv = np.argsort(mesh_pair.perm)
    src = np.array([0, 210, 405, 610])
    m.set_landmarks(np.stack([src, inv[src]], 1), ["A", "B", "C", "D"])
    m.select(m.landmarks[1].uid)
    for v in window.views:
        v.camera.orbit(0, -110)
    window.views[0].cameraChanged.emit()
    window.interaction.explore(0, 300)
    window.actions["lit"].setChecked(False)  # flat vertex colours, so pixels can be compared
    ARTIFACTS.mkdir(exist_ok=True)
    out = ARTIFACTS / f"app_screenshot_{size[0]}x{size[1]}.png"
    assert window.save_screenshot(out)
    img = QImage(str(out))
    assert img.width() > 600 and img.height() > 300
    V, _ = torus()
    colours = position_colors(V)  # the source file's own vertices, coloured independently
    expect = {0: colours, 1: colours[mesh_pair.perm]}  # target vertex j is source vertex perm[j]
    avoid = {0: [*src, 300], 1: [*inv[src], inv[300]]}
    for side in (0, 1):
        verts = _sample_vertices(window, side, avoid[side])
        got = _screen_colours(img, window, side, verts)
        err = np.abs(got - expect[side][verts]).max(axis=1)
        # the views are drawn scaled down, so a pixel blends neighbouring colours a little
        assert np.median(err) < 0.03 and np.mean(err < 0.08) > 0.8, (side, np.percentile(err, [50, 80, 95]))
        # and both views show the shape: few of these places are background white
        assert np.mean(got.min(axis=1) > 0.98) < 0.05
    # a wrong map (the torus turned by 45 degrees about its axis) shows as wrong colours
    turned = (mesh_pair.perm // 20 + 5) % 40 * 20 + mesh_pair.perm % 20
    m.set_map(turned, "wrong")
    wrong = ARTIFACTS / f"app_screenshot_wrong_{size[0]}x{size[1]}.png"
    assert window.save_screenshot(wrong)
    verts = _sample_vertices(window, 1, avoid[1])
    got = _screen_colours(QImage(str(wrong)), window, 1, verts)
    err = np.abs(got - expect[1][verts]).max(axis=1)
    assert np.median(err) > 0.1 and np.mean(err < 0.08) < 0.3, np.percentile(err, [20, 50])
    shown = np.abs(got - colours[turned][verts]).max(axis=1)
    assert np.median(shown) < 0.03 and np.mean(shown < 0.08) > 0.8
    # the landmark markers are drawn at their vertices in their palette colours
    from corrkit_app.colors import landmark_color

    view, central = window.views[1], window.centralWidget()
    visible = set(view.visible_vertices().tolist())
    # markers on the silhouette are partly hidden by the rim, so check those seen face-on
    shown = [lm for lm in m.landmarks if lm.target in visible and _facing(view, [lm.target])[0]]
    assert shown, "no landmark marker faces the camera"
    for lm in shown:
        p = view.mapTo(central, view.vertex_widget_pos(lm.target).toPoint())
        c = QImage(str(wrong)).pixelColor(p)
        np.testing.assert_allclose([c.redF(), c.greenF(), c.blueF()], landmark_color(lm.uid - 1), atol=0.1)


def test_spectral_precomputation_runs_in_background(qtbot, make_window, mesh_pair, monkeypatch):
    """While the eigenbases are computed the window shows progress and stays usable; Cancel forgets them."""
    import threading

    from corrkit_app import spectral_worker

    gate = threading.Event()
    real = spectral_worker.ensure_eigenbases

    def gated(shapes, k, cancelled=lambda: False, **kw):
        while not gate.wait(0.02):
            if cancelled():
                from corrkit.errors import CancelledError

                raise CancelledError()
        return real(shapes, k, cancelled, **kw)

    monkeypatch.setattr(spectral_worker, "ensure_eigenbases", gated)
    w = make_window(eigen_k=12)
    ready = []
    w.eigenReady.connect(lambda: ready.append(True))
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    qtbot.wait(200)
    assert w.loader.eigen_task is not None and w.busy and not ready
    assert w.progress.isVisible() and w.cancel_button.isVisible() and "Eigenbas" in w.progress.toolTip()
    w.interaction.explore(1, 5)  # the session is usable meanwhile
    assert w.interaction.pick.target == 5
    gate.set()
    qtbot.waitUntil(lambda: bool(ready), timeout=60000)
    evals, evecs = w.model.source.eigenbasis(12)
    assert evecs.shape == (800, 12) and not w.busy and not w.progress.isVisible()
    assert "Spectral precomputation done" in w.status_label.text()
    # Cancel: the UI forgets the task at once, and its late result is dropped.
    gate.clear()
    w.open_pair(mesh_pair.target, mesh_pair.source)
    qtbot.waitUntil(lambda: not w.loading, timeout=30000)
    assert w.loader.eigen_task is not None and w.progress.isVisible()
    w.cancel_button.click()
    assert w.loader.eigen_task is None and not w.progress.isVisible() and not w.busy
    assert w.status_label.text() == "Cancelled."
    gate.set()
    qtbot.wait(500)
    assert ready == [True] and w.status_label.text() == "Cancelled."


def test_wireframe_and_shading_change_the_frame(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    v = window.views[0]
    v.render_now()
    plain = v.frame.copy()
    window.actions["wire"].setChecked(True)
    v.render_now()
    wire = v.frame.copy()
    assert (np.abs(wire.astype(int) - plain).max(axis=2) > 40).mean() > 0.01
    window.actions["wire"].setChecked(False)
    window.actions["lit"].setChecked(False)
    v.render_now()
    flat = v.frame
    # Unlit: interpolated vertex colours only, never darker than the darkest vertex colour (0.12);
    # shaded: the rims facing away from the light go darker.
    assert flat.min() >= int(0.12 * 255) - 2 and plain.min() < int(0.12 * 255) - 2


def test_close_with_unsaved_landmarks_can_save(qtbot, make_window, mesh_pair, dialogs, tmp_path):
    from PySide6.QtWidgets import QMessageBox

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    target = tmp_path / "keep.txt"
    w.model.set_landmarks(np.array([[3, 4]]), ["k"])
    w.files.save_landmarks(target)
    w.model.add_landmark(10, 11)
    assert w.model.dirty
    dialogs.answers = [QMessageBox.StandardButton.Save]
    assert w.close()
    assert dialogs.kinds()[-1] == "question"
    assert target.read_text().count("\n") == 3  # header + two pairs


def test_clicking_a_landmark_marker_selects_it(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    sv = window.views[0]
    v = front_vertex(sv)
    window.model.set_landmarks(np.array([[v, 3], [(v + 400) % 800, 4]]), ["here", "there"])
    assert window.model.selected_uid is None
    window.actions["landmark_mode"].setChecked(True)
    click_vertex(qtbot, sv, v)
    assert window.model.selected_uid == window.model.landmarks[0].uid and window.interaction.pending is None
    assert window.landmark_panel.table.selectionModel().selectedRows()[0].row() == 0


def test_open_sample_in_the_window(qtbot, window):
    from corrkit_app.files import sample_pair

    try:
        sample_pair()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"sample pair not available: {exc}")
    window.files.open_sample()
    qtbot.waitUntil(lambda: not window.loading, timeout=60000)
    m = window.model
    assert m.has_pair and m.gt is not None and m.display_map is not None
    assert len(m.landmarks) >= 4 and not m.dirty
    tv = window.views[1]
    j = front_vertex(tv)
    click_vertex(qtbot, tv, j)
    assert window.interaction.pick[0] == int(m.display_map[j])
    qtbot.waitUntil(lambda: window.interaction.pick_error is not None, timeout=30000)
    assert window.interaction.pick_error == pytest.approx(0.0, abs=1e-9)


def test_indices_are_in_the_files_vertex_order(qtbot, window, mesh_pair, tmp_path):
    """A file whose vertex 0 is unused: cleaning drops it, so cleaned vertex i is file vertex i + 1."""
    from app_fixtures import _write_off, torus

    V, F = torus()
    shifted = tmp_path / "shifted.off"
    _write_off(shifted, np.vstack([[9.0, 9.0, 9.0], V]), F + 1)
    open_and_wait(qtbot, window, shifted, mesh_pair.target)
    m = window.model
    assert m.source.n_file_vertices == 801 and m.source.n_vertices == 800
    lm = m.add_landmark(5, 6)
    assert (lm.source, lm.target) == (6, 6)
    assert window.landmark_panel.table.item(0, 1).text() == "6"
    out = tmp_path / "lm.txt"
    window.files.save_landmarks(out)
    assert out.read_text().splitlines()[1].startswith("6 6")
    window.interaction.explore(0, 5)
    assert "source vertex 6 " in window.status_label.text()
    m.set_landmarks(np.array([[800, 1]]))  # the last file vertex is cleaned vertex 799
    assert m.landmark_clean(0).tolist() == [799]


def test_menus_toolbar_and_shortcuts_come_from_the_action_table(window):
    """Every table entry is in its menu once, shortcuts are unique, and the toolbar follows the table."""
    from collections import Counter

    from PySide6.QtGui import QKeySequence

    acts = window.actions
    for spec in acts.specs:
        menu = acts.menus[spec.menu]
        assert menu.actions().count(acts[spec.id]) == 1, spec.id
    keys = [key for _, key, _ in acts.shortcut_rows()]
    assert len(keys) == len(set(keys)), [k for k, n in Counter(keys).items() if n > 1]
    assert {"Ctrl+M", "Ctrl+G", "Ctrl+L", "L", "K", "W", "H", "R", "F5", "F6", "Ctrl+E"} <= set(keys)
    assert acts["open"].shortcut() == QKeySequence(QKeySequence.StandardKey.Open)
    on_bar = [a for a in acts.toolbar.actions() if not a.isSeparator()]
    assert on_bar[:4] == [acts["open"], acts["landmark_mode"], acts["undo"], acts["redo"]]
    assert [a.text() for a in on_bar[-4:]] == ["&Correspondence colours", "C&onfidence colours", "&Error colours",
                                               "&Plain"]
    assert [a.iconText() for a in on_bar[-4:]] == ["Correspondence", "Confidence", "Error", "Plain"]
    assert acts["suggest"] in on_bar and acts["suggest"].shortcut().toString() == "S"
    # enabling follows the session: nothing that needs shapes works before a pair is loaded
    assert not acts["map"].isEnabled() and not acts["export_all"].isEnabled() and acts["open"].isEnabled()
    # dock toggles join the View menu
    texts = [a.text() for a in acts.menus["View"].actions()]
    assert "Landmarks" in texts and "Pipeline" in texts
    # the undo action names the command it would undo
    assert not acts["undo"].isEnabled()
