"""Round 15 fixes in the app (docs/studies/fix15.md): defects earlier rounds left."""

from __future__ import annotations

import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

from corrkit.errors import ShapeWarning


def _warn_beside(collect: bool) -> list[str]:
    """Warn on another thread and wait for it: ``collect``, inside its own collector (a re-match, whose
    collected warnings are returned: its banner's), else with none (its warning goes to stderr)."""
    from corrkit.thread_warnings import thread_warnings

    own: list[str] = []

    def other() -> None:
        if collect:
            with thread_warnings() as sink:
                warnings.warn("the re-match's note", ShapeWarning, stacklevel=1)
            own.extend(sink)
        else:
            warnings.warn("a stray note", ShapeWarning, stacklevel=1)

    t = threading.Thread(target=other)
    t.start()
    t.join(10)
    return own


@pytest.fixture
def loader(app_model):
    """A Qt-free loader and its call queue."""
    app, q = app_model
    return app.loader, q


@pytest.mark.parametrize("collect", [True, False], ids=["rematch", "stray"])
def test_another_threads_warning_during_a_load_stays_out_of_the_loads_notes(loader, mesh_pair, monkeypatch,
                                                                            collect):
    """The load recorded warnings with the process-global ``catch_warnings``, so a warning raised on
    another thread while it ran went into the load's notes (a stray one; a re-match's has had its own
    collector since review14). Both threads now collect with ``thread_warnings``."""
    import corrkit_app.loading as loading

    loader, q = loader
    beside: list[list[str]] = []
    read = loading.read_ground_truth

    def read_and_warn(*args, **kwargs):  # on the load's thread, inside the load
        warnings.warn("the load's note", ShapeWarning, stacklevel=1)
        beside.append(_warn_beside(collect))
        return read(*args, **kwargs)

    monkeypatch.setattr(loading, "read_ground_truth", read_and_warn)
    notes: list[list[str]] = []
    loader.events.notes.connect(notes.append)
    loader.open_pair(mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    assert q.wait_until(lambda: not loader.loading, 60)
    assert loader.model.gt is not None
    assert notes == [["the load's note"]]
    assert beside == [["the re-match's note"] if collect else []]


@pytest.mark.parametrize("collect", [True, False], ids=["rematch", "stray"])
def test_another_threads_warning_during_a_landmark_load_stays_out_of_its_messages(loader, mesh_pair, monkeypatch,
                                                                                  tmp_path, collect):
    """The same for a landmark file loaded on the UI thread."""
    import corrkit_app.loading as loading

    loader, q = loader
    loader.open_pair(mesh_pair.source, mesh_pair.target)
    assert q.wait_until(lambda: not loader.loading, 60)
    path = tmp_path / "lm.txt"
    path.write_text("0 0\n5 5\n")
    beside: list[list[str]] = []
    read = loading.read_landmark_files

    def read_and_warn(*args, **kwargs):
        warnings.warn("the landmark file's note", ShapeWarning, stacklevel=1)
        beside.append(_warn_beside(collect))
        return read(*args, **kwargs)

    monkeypatch.setattr(loading, "read_landmark_files", read_and_warn)
    messages: list[tuple[str, str]] = []
    loader.events.message.connect(lambda level, text: messages.append((level, text)))
    loader.load_landmarks([path])
    assert messages == [("warning", "the landmark file's note")]
    assert beside == [["the re-match's note"] if collect else []]


def test_a_collector_inside_another_on_one_thread_hands_back_to_it():
    """A load task's collector around a block that collects again (a nested use) lost the rest."""
    from corrkit.thread_warnings import thread_warnings

    with thread_warnings() as outer:
        warnings.warn("before", ShapeWarning, stacklevel=1)
        with thread_warnings() as inner:
            warnings.warn("inside", ShapeWarning, stacklevel=1)
        warnings.warn("after", ShapeWarning, stacklevel=1)
    assert outer == ["before", "after"] and inner == ["inside"]


def test_a_session_saved_after_a_vts_file_vanished_says_so_and_keeps_the_rest(qtbot, make_window, mesh_pair,
                                                                               dialogs, tmp_path):
    """With one of two ``.vts`` files gone since the load, Save session wrote the session without
    ground truth and said nothing: now a warning (and the status) says so; map and landmarks are kept."""
    import shutil

    from app_fixtures import open_and_wait

    from corrkit.export import read_session

    vs, vt = (Path(shutil.copy(p, tmp_path / p.name)) for p in mesh_pair.vts)
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target, gt=[vs, vt])
    w.model.set_map(mesh_pair.perm.copy(), "exact")
    w.model.add_landmark(3, int(np.flatnonzero(mesh_pair.perm == 3)[0]))
    vt.unlink()
    path = w.workbench.save_session(tmp_path / "s.json")
    warned = [t for level, t in w.messages if level == "warning"]
    assert len(warned) == 1 and "without its ground truth" in warned[0] and vt.name in warned[0]
    assert ("warning", warned[0]) in dialogs.calls
    assert "1 warning" in w.status_bar.label.text()
    s = read_session(path)
    assert s.ground_truth == ()
    assert np.array_equal(s.p2p_file, mesh_pair.perm) and len(s.landmarks) == 1
    exported = w.workbench.export_to(tmp_path / "out", ["session"])  # Export > Session: the same warning
    assert [t for level, t in w.messages if level == "warning"] == warned * 2
    assert read_session(exported[0]).ground_truth == ()


def test_export_everything_from_the_menu_shows_a_vanished_vts_warning(qtbot, make_window, mesh_pair, tmp_path,
                                                                      monkeypatch):
    """The menu's Export runs on a worker thread: the session exporter's warning about a ``.vts`` file
    gone since the load must still reach the window (it was collected on the UI thread only)."""
    import shutil

    from app_fixtures import open_and_wait

    vs, vt = (Path(shutil.copy(p, tmp_path / p.name)) for p in mesh_pair.vts)
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target, gt=[vs, vt])
    w.model.set_map(mesh_pair.perm.copy(), "exact")
    vt.unlink()
    folder = tmp_path / "all"
    folder.mkdir()
    monkeypatch.setattr(w.dialogs, "folder", lambda *a, **k: str(folder))
    said, status = [], w.status  # every status text: the confidence, computed after, takes the status bar
    monkeypatch.setattr(w, "status", lambda text: (said.append(text), status(text)))
    w.actions["export_all"].trigger()
    qtbot.waitUntil(lambda: any(t.startswith("Exported ") for t in said), timeout=60000)
    warned = [t for level, t in w.messages if level == "warning"]
    assert len(warned) == 1 and "without its ground truth" in warned[0] and vt.name in warned[0]
