"""The main window with real widgets: loading pairs (files, drops, the sample, cancelling), the
background precomputation and the action table. Picking, landmark files and rendering have their
own modules (test_app_picking.py, test_app_landmark_files.py, test_app_rendering.py)."""

from __future__ import annotations

import pytest
from app_fixtures import click_vertex, front_vertex, open_and_wait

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
