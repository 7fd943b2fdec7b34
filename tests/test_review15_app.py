"""Defects found by review15 in round 15's app changes (docs/studies/review15.md); each test fails
without its fix."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from app_fixtures import open_and_wait
from workbench_fixtures import run_small_zoomout

pytestmark = pytest.mark.gui


def _held_export_everything(qtbot, w, folder, monkeypatch) -> threading.Event:
    """Export > Everything into ``folder`` with its worker held before it writes; set the event to let it go."""
    import corrkit.export

    go, started = threading.Event(), threading.Event()
    real = corrkit.export.run_exporters

    def held(*args, **kwargs):
        started.set()
        assert go.wait(60)
        return real(*args, **kwargs)

    monkeypatch.setattr(corrkit.export, "run_exporters", held)
    monkeypatch.setattr(w.dialogs, "folder", lambda *a, **k: str(folder))
    w.actions["export_all"].trigger()
    qtbot.waitUntil(started.is_set, timeout=10000)
    return go


def test_a_map_changed_during_export_everything_does_not_give_the_export_its_confidence(
        qtbot, make_window, mesh_pair, tmp_path, monkeypatch):
    # Export > Everything takes its bundle (map, landmarks, ...) when chosen, but added the confidence
    # of the map shown when the worker finished: a map loaded or a step run meanwhile had its
    # confidence written as <prefix>_confidence.txt next to the other map's files.
    from corrkit.mapio import confidence_to_file_order

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    m = w.model
    exported = m.p2p
    qtbot.waitUntil(lambda: w.correction_ui.correction.confidence_of(exported) is not None, timeout=60000)
    expected = confidence_to_file_order(w.correction_ui.correction.confidence_of(exported), m.target)
    folder = tmp_path / "all"
    folder.mkdir()
    go = _held_export_everything(qtbot, w, folder, monkeypatch)
    m.set_map(np.roll(exported, 7), "another map")  # (File > Load map, a step) while the export writes
    go.set()
    seen = []  # the status bar's texts (a confidence written later takes it)
    qtbot.waitUntil(lambda: seen.append(w.status_label.text()) or (
        any(t.startswith("Exported ") for t in seen) and not w.app.tasks.busy), timeout=60000)
    qtbot.wait(50)
    conf = folder / f"{m.source.name}--{m.target.name}_confidence.txt"
    if conf.exists():
        written = np.loadtxt(conf, comments="#")
        np.testing.assert_allclose(written, expected, atol=1e-5)
    else:
        assert any("confidence was not written" in t for t in seen)


def test_a_second_export_while_the_first_writes_is_refused(qtbot, make_window, mesh_pair, dialogs, tmp_path,
                                                            monkeypatch):
    # The Export menu's worker (user15) let a second export start while the first was writing: into
    # one folder the files ended as a mix of the two bundles (each file whole, from either).
    import corrkit.export

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    folder = tmp_path / "all"
    folder.mkdir()
    go = _held_export_everything(qtbot, w, folder, monkeypatch)
    calls, held = [], corrkit.export.run_exporters
    monkeypatch.setattr(corrkit.export, "run_exporters", lambda *a, **k: (calls.append(1), held(*a, **k))[1])
    w.actions["export_all"].trigger()  # again, while the first is held
    qtbot.wait(100)
    go.set()
    qtbot.waitUntil(lambda: not w.app.tasks.busy, timeout=60000)
    assert calls == []
    assert "critical" in dialogs.kinds() and "still being written" in dialogs.calls[-1][1]
    w.actions["export_all"].trigger()  # once the first is done, exporting again works
    qtbot.waitUntil(lambda: calls == [1] and not w.app.tasks.busy, timeout=60000)


def test_closing_the_window_while_an_export_writes_lets_it_finish(qtbot, make_window, mesh_pair, tmp_path,
                                                                  monkeypatch):
    # Closing cancelled every task and waited SHUTDOWN_WAIT (3 s) for them; the export worker does not
    # stop at a cancel and Export > Everything takes 2.5-3.3 s on FAUST_r, so a close could end the
    # process with part of the user's files written, and nothing said.
    import corrkit_app.app_model as app_model

    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    run_small_zoomout(qtbot, w)
    folder = tmp_path / "all"
    folder.mkdir()
    go = _held_export_everything(qtbot, w, folder, monkeypatch)
    monkeypatch.setattr(app_model, "SHUTDOWN_WAIT", 0.2)  # a writer slower than the wait for cancelled tasks
    threading.Timer(1.0, go.set).start()
    w.close()
    m = w.model
    assert (folder / f"{m.source.name}--{m.target.name}_target_to_source.txt").is_file()
