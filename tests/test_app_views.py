"""Views at the device pixel ratio, labels of markers outside the image, and the re-match toggle's
default (issue 13, items 4 and 6)."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import click_vertex, front_vertex, open_and_wait

pytestmark = pytest.mark.gui


def _shape_box(view) -> tuple[float, float]:
    """Fraction of the view's width and height covered by the shape in its last frame."""
    ys, xs = np.nonzero(view.frame.min(axis=2) < 235)
    h, w = view.frame.shape[:2]
    return (xs.max() - xs.min() + 1) / w, (ys.max() - ys.min() + 1) / h


def test_views_render_at_the_device_pixel_ratio(qtbot, make_window, mesh_pair, monkeypatch):
    """On a screen with two device pixels per widget unit the frame has twice the widget's size (no
    blurry upscaling), the shape still fills it, and a click picks the vertex under the cursor."""
    from corrkit_app import renderer
    from corrkit_app.view import MeshView

    monkeypatch.setattr(MeshView, "devicePixelRatioF", lambda self: 2.0)
    # room in the renderer pool for this window's two views (earlier tests of the session may
    # have filled it, and a full pool scales a smaller renderer up, by design)
    monkeypatch.setattr(renderer, "POOL_LIMIT", renderer.pool_size() + 2)
    w = make_window()
    w.resize(1000, 650)
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    qtbot.waitUntil(lambda: not any(v.resizing for v in w.views), timeout=5000)
    for v in w.views:
        v.fit_renderer()
    w.render_all()
    for view in w.views:
        assert view.device_size() == (2 * view.width(), 2 * view.height())
        assert view.frame.shape[:2] == (2 * view.height(), 2 * view.width())
        assert (view.camera.width, view.camera.height) == view.device_size()
        assert max(_shape_box(view)) > 0.8
    tv = w.views[1]
    j = front_vertex(tv)
    pos = tv.vertex_widget_pos(j)  # widget units: half the image pixels
    px, _ = tv.camera.project(tv.vertices[[j]])
    np.testing.assert_allclose([pos.x(), pos.y()], px[0] / 2, atol=1e-9)
    click_vertex(qtbot, tv, j)
    assert w.interaction.pick is not None and w.interaction.pick.target == j


def test_labels_of_markers_outside_the_image_are_hidden(qtbot, window, mesh_pair):
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    m = window.model
    m.set_landmarks(np.array([(0, 0), (200, 200), (400, 400), (600, 600)]), ["A", "B", "C", "D"])
    window.actions["link"].setChecked(False)
    tv = window.views[1]
    tv.render_now()
    shown_home = {text for _, text, _ in tv._visible_labels}
    assert len(shown_home) >= 2  # at home, the labels of the markers facing the camera show
    # close up on B: the other markers project outside the image, and their labels go
    tv.frame_vertex(200, 0.05 * tv.camera.radius)
    tv.render_now()
    px, z = tv.camera.project(tv.vertices[[0, 200, 400, 600]])
    inside = tv.image_contains(px) & (z > 0)
    assert inside[1] and not inside.all()
    shown = {text for _, text, _ in tv._visible_labels}
    assert "B" in shown
    for k, name in enumerate("ABCD"):
        if not inside[k]:
            assert name not in shown, name
    # every label drawn lies inside the widget
    for pos, _, _ in tv._visible_labels:
        assert 0 <= pos.x() < tv.width() and 0 <= pos.y() < tv.height()
    tv.reset_camera()
    tv.render_now()
    assert {text for _, text, _ in tv._visible_labels} == shown_home


def test_rematch_after_edits_is_on_by_default_and_the_toggle_stops_it(qtbot, app_env, dialogs, o3d_pool,
                                                                       mesh_pair):
    from corrkit_app.build import build_app

    w = build_app(interactive=True, eigen_k=0)  # the defaults corrkit-app starts with
    try:
        w.resize(1300, 700)
        w.show()
        qtbot.waitExposed(w)
        assert w.actions["auto_rematch"].isChecked() and w.app.correction.auto
        open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
        c, m = w.app.correction, w.model
        w.actions["auto_rematch"].trigger()  # off
        assert not c.auto
        m.add_landmark(10, 10)
        assert not c.running and m.p2p is None
        w.actions["auto_rematch"].trigger()  # on again: the map is out of date, so it re-matches now
        assert c.auto and c.running
        c.cancel()
    finally:
        w.interactive = False
        w.close()
        w.deleteLater()
