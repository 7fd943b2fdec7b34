"""A landmark file the app read as 1-based stays 1-based when the app saves into it (File > Save
rewrote it 0-based, so a tool that reads it 1-based, ``corrkit match --landmarks-one-based`` included,
was one off at every index); a new file is 0-based; the base survives an autosave restore."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait

from corrkit.landmarks import read_landmarks, write_landmarks


def test_write_landmarks_one_based_round_trip(tmp_path):
    pairs = np.array([[0, 4], [7, 2]])
    path = write_landmarks(tmp_path / "l.txt", pairs, ["a", ""], one_based=True)
    text = path.read_text()
    assert "1-based" in text.splitlines()[0] and "1 5  # a" in text and "\n8 3\n" in text
    assert np.array_equal(read_landmarks(path, one_based=True), pairs)
    assert np.array_equal(read_landmarks(write_landmarks(tmp_path / "z.txt", pairs)), pairs)


@pytest.mark.gui
def test_save_keeps_a_one_based_file_one_based_and_save_as_writes_zero_based(qtbot, window, mesh_pair, tmp_path,
                                                                              monkeypatch):
    monkeypatch.setenv("CORRKIT_AUTOSAVE_DIR", str(tmp_path / "autosave"))
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    n_s, n_t = window.model.source.n_file_vertices, window.model.target.n_file_vertices
    matlab = tmp_path / "matlab_landmarks.txt"
    matlab.write_text(f"1 1\n{n_s} {n_t}\n10 20\n")
    window.loader.load_landmarks([matlab], one_based=True)
    pairs, _ = window.model.landmark_arrays()

    assert window.files.save_landmarks_default()  # File > Save, unedited
    assert "1-based" in matlab.read_text().splitlines()[0]
    assert np.array_equal(read_landmarks(matlab, one_based=True), pairs)

    window.model.delete_landmark(window.model.landmarks[-1].uid)  # an edit, then Save again
    assert window.files.save_landmarks_default()
    assert np.array_equal(read_landmarks(matlab, one_based=True), pairs[:2])

    other = tmp_path / "new_landmarks.txt"
    assert window.files.save_landmarks(other)  # Save as: a new file is 0-based
    assert np.array_equal(read_landmarks(other), pairs[:2]) and "0-based" in other.read_text()
    assert not window.model.landmark_one_based


def test_autosave_state_keeps_the_landmark_file_base(tmp_path):
    from corrkit.shape import Shape
    from corrkit_app.model import SessionModel
    from corrkit_app.session_state import ViewState, build_state, parse_state, restore_landmarks

    V = np.random.default_rng(0).normal(size=(30, 3))
    F = np.array([[0, 1, 2], [1, 2, 3]])
    m = SessionModel()
    m.set_pair(Shape(V, F, name="s"), Shape(V, F, name="t"))
    m.set_landmarks(np.array([[0, 1]]), ["x"])
    m.mark_saved(tmp_path / "l.txt", one_based=True)
    view = ViewState()
    state = build_state(m, (tmp_path / "s.off", tmp_path / "t.off"), view)

    fresh = SessionModel()
    fresh.set_pair(m.source, m.target)
    restore_landmarks(parse_state(state, fresh), fresh, None, lambda q: False)
    assert fresh.landmark_path == tmp_path / "l.txt" and fresh.landmark_one_based
