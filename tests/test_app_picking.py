"""Picking in the main window with real widgets: the mapped vertex of a click on either shape, and
landmarks added, renamed, moved, deleted and selected by clicks, with undo."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import click_vertex, front_vertex, open_and_wait

pytestmark = pytest.mark.gui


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
