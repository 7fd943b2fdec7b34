"""What the main window's views show, with real widgets: linked cameras, error colours from a ground
truth, the screenshot's pixels, wireframe and shading."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import ARTIFACTS, open_and_wait, screen_colours

pytestmark = pytest.mark.gui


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

    # A drag after each view was framed on its own region (a suggestion) turns the other view about
    # its own framing; it used to snap to the dragged view's relative state.
    t_vertex, s_vertex = 3, 40
    extent = 0.1 * float(np.ptp(sv.vertices, axis=0).max())
    window.view_pair.frame_regions(t_vertex, extent, s_vertex, extent)
    centre, R_s, R_t0 = sv.camera.center.copy(), sv.camera.R.copy(), tv.camera.R.copy()
    c = tv.rect().center()
    qtbot.mousePress(tv, Qt.MouseButton.LeftButton, pos=c)
    for k in range(1, 4):
        qtbot.mouseMove(tv, QPoint(c.x() + 15 * k, c.y()))
    qtbot.mouseRelease(tv, Qt.MouseButton.LeftButton, pos=QPoint(c.x() + 45, c.y()))
    np.testing.assert_allclose(sv.camera.center, centre, atol=1e-12)  # still on its region
    np.testing.assert_allclose(sv.camera.R @ R_s.T, tv.camera.R @ R_t0.T, atol=1e-9)  # the same turn
    assert not np.allclose(sv.camera.R, tv.camera.R)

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
    assert len(cand) > 40  # 1000x650 is really 650 px tall now (was held at 687): smaller views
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
        got = screen_colours(img, window, side, verts)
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
    got = screen_colours(QImage(str(wrong)), window, 1, verts)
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
