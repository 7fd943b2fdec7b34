"""The main window's files with real widgets: landmark files (.txt, .pp) saved and read back, a bad
file that keeps the session, the autosave, unsaved landmarks on close, and file vertex order."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait

pytestmark = pytest.mark.gui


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
    window.files.handle_dropped([tmp_path / "thing.e57"])  # a scanner format corrkit does not read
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
