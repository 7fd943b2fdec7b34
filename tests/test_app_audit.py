"""Findings of a new user's audit of the correction loop (docs/studies/app_audit.md), each checked in the real window:
the re-match says whether the edit helped (mean confidence before and after), the confidence the
colours show can be exported, and opening a session is not overridden by the pair's autosave."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from app_fixtures import open_and_wait, open_sample_for_ifm

pytestmark = pytest.mark.usefixtures("warm_sample_cache")  # (the tests are about the window)


def _rematched(qtbot, w):
    c = w.app.correction
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running, timeout=600000)
    qtbot.wait(20)


@pytest.mark.gui
def test_a_rematch_says_the_mean_confidence_before_and_after_the_edit(qtbot, make_window):
    # Without ground truth the user cannot tell whether a click helped: the result line says the
    # new map's mean confidence and the one of the map the edit started from.
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    w.actions["rematch_now"].trigger()
    _rematched(qtbot, w)
    before = c.confidence_of(m.p2p)
    assert before is not None
    j = 900
    m.add_landmark(m.gt.source_for_target(j), j)
    assert c.running
    job = c.job
    _rematched(qtbot, w)
    after = c.confidence_of(m.p2p)
    assert c.last_job is job and after is not None and m.p2p[j] == m.gt.source_for_target(j)
    text = w.result_label.toolTip()
    assert text.startswith("Re-matched with the full method")
    assert f"mean confidence {after.mean():.2f} (was {before.mean():.2f})" in text
    assert text == w.workbench.panel.status_label.text()
    # the start of the line, which a narrow window's bar keeps, holds the figure
    assert text.index("mean confidence") < 60
    # the left of the status bar does not repeat it: it says what to do next
    from corrkit_app.correction_ui import NEXT_STEP

    assert w.status_label.text() == NEXT_STEP


def _read_confidence(path):
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# corrkit confidence")
    return np.loadtxt(path, comments="#")


@pytest.mark.gui
def test_the_confidence_shown_can_be_exported_in_file_order(qtbot, make_window, tmp_path):
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c, ui = w.model, w.app.correction, w.correction_ui
    assert w.actions["export_confidence"].text().replace("&", "") == "Confidence…"
    w.actions["rematch_now"].trigger()
    _rematched(qtbot, w)
    conf = c.confidence_of(m.p2p)
    out = ui.export_confidence(tmp_path / "conf.txt")
    values = _read_confidence(out)
    assert values.shape == (m.target.n_file_vertices,)
    np.testing.assert_allclose(values, conf[m.target.file_to_clean], atol=1e-6)
    # Export > Everything writes it beside the maps
    files = w.workbench.export_to(tmp_path / "all")
    names = [p.name for p in files]
    assert f"{m.source.name}--{m.target.name}_confidence.txt" in names
    # a loaded map's confidence is not known yet: computed off the UI thread, then written
    mapfile = tmp_path / "map.txt"
    np.savetxt(mapfile, m.source.to_file_indices(m.p2p)[m.target.file_to_clean], fmt="%d")
    w.files.load_map(mapfile)
    qtbot.wait(20)
    assert c.confidence_of(m.p2p) is None
    late = tmp_path / "late.txt"
    assert ui.export_confidence(late) is None and not late.exists()
    qtbot.waitUntil(late.exists, timeout=120000)
    np.testing.assert_allclose(_read_confidence(late), c.confidence_of(m.p2p)[m.target.file_to_clean], atol=1e-6)


@pytest.mark.gui
def test_opening_a_session_keeps_its_landmarks_and_map_over_the_autosave(qtbot, make_window, tmp_path):
    w = make_window(autosave=True)
    open_sample_for_ifm(qtbot, w)
    m = w.model
    w.workbench.run()
    qtbot.waitUntil(lambda: m.p2p is not None and w.workbench.idle, timeout=600000)
    session = w.workbench.save_session(tmp_path / "s.json")
    saved_map = m.p2p.copy()
    m.add_landmark(10, 20)  # an unsaved edit after the session: the autosave has 6 landmarks
    w.write_autosave()
    w.autosaver.enabled = False  # the app is killed: no last write, no question at close
    w.close()
    w2 = make_window(autosave=True)
    w2.workbench.open_session(session)
    qtbot.waitUntil(lambda: not w2.loading and w2.model.p2p is not None, timeout=60000)
    qtbot.wait(50)
    m2 = w2.model
    assert len(m2.landmarks) == 5 and np.array_equal(m2.p2p, saved_map)
    # the banner does not claim the autosave's landmarks; it says where they were kept
    text = w2.banner.text
    assert "6 unsaved landmarks, " not in text and "not the autosave's 6 unsaved landmarks" in text
    kept = Path(text.split("kept in ")[1].split(" (File > Load landmarks)")[0])
    w2.files.load_landmarks([kept])
    qtbot.wait(20)
    assert len(m2.landmarks) == 6 and (m2.landmarks[-1].source, m2.landmarks[-1].target) == (
        m.file_index(0, 10), m.file_index(1, 20))


@pytest.mark.gui
def test_hiding_the_live_plot_gives_a_narrow_windows_views_its_width(qtbot, window):
    # At 1000 x 650 the live plot (at its minimum width) and the dock leave each view about 200 px:
    # View > Live plot (P) hides it and the views share its width; the shapes still fill them.
    from corrkit.samples import sample_pair

    files = sample_pair()
    window.resize(1000, 650)
    open_and_wait(qtbot, window, files["source"], files["target"], map=files["gt"])
    widths = [v.width() for v in window.views]
    act = window.actions["plot"]
    assert act.isChecked() and act.shortcut().toString() == "P"
    act.trigger()
    assert not window.workbench.plot.isVisible()
    # the layout follows in the event loop
    qtbot.waitUntil(lambda: all(v.width() > 1.4 * b for v, b in zip(window.views, widths, strict=True)), timeout=5000)
    qtbot.waitUntil(lambda: not any(v.resizing for v in window.views), timeout=5000)
    window.render_all()
    for v in window.views:
        w, h = v.device_size()
        assert v.frame.shape[:2] == (h, w) and v.camera.width == w
    act.trigger()
    assert window.workbench.plot.isVisible()
    qtbot.waitUntil(lambda: all(abs(v.width() - b) <= 0.1 * b for v, b in zip(window.views, widths, strict=True)),
                    timeout=5000)


@pytest.mark.gui
def test_suggestions_skip_a_partial_maps_unmatched_target_vertices(qtbot, window, tmp_path):
    # A partial map gives -1 (no counterpart) to part of the target; their confidence is 0, so they
    # were suggested first, asking for a click on a source point that does not exist.
    from corrkit.samples import sample_pair

    files = sample_pair()
    open_and_wait(qtbot, window, files["source"], files["target"], gt=[files["gt"]])
    m, c = window.model, window.app.correction
    gt = np.loadtxt(files["gt"], comments="#").astype(int)
    gt[:400] = -1  # target file vertices 0..399 unmatched
    path = tmp_path / "partial_map.txt"
    np.savetxt(path, gt, fmt="%d", header="index-base: 0", comments="# ")
    window.files.load_map(path)
    qtbot.wait(20)
    assert (m.p2p < 0).sum() == 400
    window.correction_ui.suggest_landmark()
    qtbot.waitUntil(lambda: window.interaction.suggested is not None, timeout=120000)
    assert len(c.suggestions) == 5 and all(m.p2p[j] >= 0 for j in c.suggestions)


@pytest.mark.gui
def test_the_landmark_table_shows_every_column_in_a_narrow_window(qtbot, window):
    # At 1000 x 650 the dock is about 310 px wide: the Residual column (which landmarks the map
    # disagrees with) was cut off behind a horizontal scroll bar, the names cut to a letter.
    from corrkit.samples import sample_pair
    from corrkit_app.landmark_panel import COL_NAME, COL_RESIDUAL

    files = sample_pair()
    window.resize(1000, 650)
    open_and_wait(qtbot, window, files["source"], files["target"], landmarks=[files["landmarks"]])
    window.landmark_dock.raise_()
    qtbot.waitUntil(window.landmark_panel.table.isVisible, timeout=5000)
    qtbot.wait(50)
    table = window.landmark_panel.table
    header = table.horizontalHeader()
    assert table.rowCount() == 5
    right = header.sectionViewportPosition(COL_RESIDUAL) + header.sectionSize(COL_RESIDUAL)
    assert right <= table.viewport().width() and not table.horizontalScrollBar().isVisible()
    assert header.sectionSize(COL_NAME) >= 80  # room for a name, not only its colour swatch


@pytest.mark.gui
def test_a_restored_autosave_says_how_to_get_the_map_of_its_landmarks_back(qtbot, make_window):
    # After a crash the landmarks come back but not their map (maps are not autosaved): the banner
    # said only "Restored ... 6 unsaved landmarks", and the views showed no map.
    from corrkit.samples import sample_pair

    files = sample_pair()
    w = make_window(autosave=True)
    open_and_wait(qtbot, w, files["source"], files["target"], landmarks=[files["landmarks"]])
    w.model.add_landmark(10, 20)
    w.write_autosave()
    w.autosaver.enabled = False  # killed: no last write, no question
    w.close()
    w2 = make_window(autosave=True)
    open_and_wait(qtbot, w2, files["source"], files["target"])
    assert len(w2.model.landmarks) == 6 and w2.model.p2p is None
    assert "Re-match now (Ctrl+R)" in w2.banner.text
    assert w2.actions["rematch_now"].shortcut().toString() == "Ctrl+R"


@pytest.mark.gui
def test_undo_brings_back_the_earlier_maps_confidence(qtbot, make_window):
    # Only the newest map's confidence was kept: after Ctrl+Z the confidence colours had to be
    # computed again, and the next edit's result line had no "(was …)" to compare with.
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    w.actions["rematch_now"].trigger()
    _rematched(qtbot, w)
    first, conf_first = m.p2p, c.confidence_of(m.p2p)
    m.add_landmark(m.gt.source_for_target(900), 900)
    _rematched(qtbot, w)
    assert m.p2p is not first
    w.actions["mode_confidence"].trigger()
    w.actions["undo"].trigger()
    assert m.p2p is first and not c.running
    np.testing.assert_array_equal(c.confidence_of(m.p2p), conf_first)
    from corrkit_app.colors import confidence_colors

    np.testing.assert_allclose(w.colouring.target_view_colors, confidence_colors(conf_first))
    m.add_landmark(m.gt.source_for_target(300), 300)  # a new edit from the restored map
    _rematched(qtbot, w)
    assert f"(was {conf_first.mean():.2f})" in w.result_label.toolTip()


def _sample_with_map(qtbot, window):
    from corrkit.samples import sample_pair

    files = sample_pair()
    open_and_wait(qtbot, window, files["source"], files["target"], map=files["gt"])
    return files


@pytest.mark.gui
def test_a_confidence_export_to_a_bad_path_is_an_error_message(qtbot, window, dialogs, tmp_path):
    # atomicio reports a path it cannot write as OutputError (not OSError): it reached the
    # excepthook as an "Unexpected error" instead of the error dialog
    _sample_with_map(qtbot, window)
    m, c = window.model, window.app.correction
    c.provide_confidence(m.p2p, np.full(m.target.n_vertices, 0.5))
    assert window.correction_ui.export_confidence(tmp_path) is None  # a folder, not a file
    assert dialogs.kinds() == ["critical"] and "is a folder" in dialogs.calls[0][1]


@pytest.mark.gui
def test_a_waiting_confidence_export_is_dropped_when_another_pair_is_opened(qtbot, window, tmp_path, monkeypatch):
    files = _sample_with_map(qtbot, window)
    m, c, ui = window.model, window.app.correction, window.correction_ui
    monkeypatch.setattr(c, "request_confidence", lambda: 1)  # the first map's confidence never arrives
    out = tmp_path / "first_pair_confidence.txt"
    assert ui.export_confidence(out) is None
    open_and_wait(qtbot, window, files["target"], files["source"])  # another pair
    m.set_map(np.zeros(m.target.n_vertices, dtype=np.int64))
    c.provide_confidence(m.p2p, np.full(m.target.n_vertices, 0.5))
    assert c.confidence_of(m.p2p) is not None
    assert not out.exists()  # the other pair's confidence is not written under the first pair's name


@pytest.mark.gui
def test_a_waiting_confidence_export_is_dropped_when_the_map_changes(qtbot, window, tmp_path, monkeypatch):
    # The export was asked for the map shown then; a re-match's newer map and its confidence used to
    # land in that file instead.
    _sample_with_map(qtbot, window)
    m, c, ui = window.model, window.app.correction, window.correction_ui
    monkeypatch.setattr(c, "request_confidence", lambda: 1)  # the asked map's confidence is not ready yet
    out = tmp_path / "conf.txt"
    assert ui.export_confidence(out) is None
    m.set_map(m.p2p.copy())  # the same map again (undo/redo copies): the export still waits
    assert ui._pending_export == out
    m.set_map(np.roll(m.p2p, 1))  # another map
    assert "the map changed" in window.status_label.text()
    c.provide_confidence(m.p2p, np.full(m.target.n_vertices, 0.5))
    assert c.confidence_of(m.p2p) is not None
    assert not out.exists()


@pytest.mark.gui
def test_unsaved_landmarks_that_cannot_be_kept_beside_an_opened_session_are_reported(qtbot, make_window, tmp_path,
                                                                                    monkeypatch):
    # The pair file is written through atomicio, which reports a failure as OutputError, not
    # OSError: it escaped the restore, so the banner and the markers of the session never came.
    from corrkit.atomicio import OutputError

    w = make_window(autosave=True)
    files = _sample_with_map(qtbot, w)
    w.files.load_landmarks([files["landmarks"]])
    qtbot.wait(20)
    session = w.workbench.save_session(tmp_path / "s.json")
    w.model.add_landmark(10, 20)
    w.write_autosave()
    w.autosaver.enabled = False
    w.close()

    def refuse(path, *args, **kwargs):
        raise OutputError("the disk is full", path=path)

    monkeypatch.setattr("corrkit_app.files.write_landmark_file", refuse)
    w2 = make_window(autosave=True)
    w2.workbench.open_session(session)
    qtbot.waitUntil(lambda: not w2.loading and w2.model.p2p is not None, timeout=60000)
    qtbot.wait(50)
    assert len(w2.model.landmarks) == 5
    assert "the disk is full" in w2.banner.text
    # the autosave that holds them was renamed out of the next write's way (a rename needs no space)
    kept = list(w2.autosaver.file().parent.glob(f"{w2.autosaver.file().stem}.unsaved-*.json"))
    assert len(kept) == 1 and str(kept[0]) in w2.banner.text
    from corrkit_app.autosave import read_autosave

    assert len(read_autosave(kept[0])["landmarks"]) == 6


@pytest.mark.gui
def test_an_autosave_that_cannot_be_written_is_a_warning(qtbot, make_window, monkeypatch):
    # atomicio reports a full disk as OutputError, not OSError: the autosave timer's write reached
    # the excepthook ("Unexpected error") instead of the warning
    from corrkit.atomicio import OutputError

    w = make_window(autosave=True)
    _sample_with_map(qtbot, w)

    def refuse(path, *args, **kwargs):
        raise OutputError("the disk is full", path=path)

    monkeypatch.setattr("corrkit_app.autosave.write_autosave", refuse)
    w.write_autosave()
    level, text = w.dialogs.messages[-1]
    assert level == "warning" and text.startswith("autosave failed") and "the disk is full" in text
    assert w.status_label.text().startswith("Autosave failed")
    w.autosaver.enabled = False


@pytest.mark.gui
def test_a_session_open_replaced_by_another_pair_does_not_hide_that_pairs_autosave(qtbot, make_window, tmp_path):
    # Opening a pair while a session's meshes load cancels that load, but the session stayed
    # pending: the other pair's autosave was then treated as overridden by the session, its
    # unsaved landmarks put aside and not shown.
    w = make_window(autosave=True)
    files = _sample_with_map(qtbot, w)
    session = w.workbench.save_session(tmp_path / "s.json")
    open_and_wait(qtbot, w, files["target"], files["source"])  # the other pair, swapped
    w.model.add_landmark(10, 20)
    w.model.add_landmark(30, 40)
    w.write_autosave()
    w.autosaver.enabled = False
    w.close()
    w2 = make_window(autosave=True)
    w2.workbench.open_session(session)
    open_and_wait(qtbot, w2, files["target"], files["source"])  # before the session's meshes arrive
    assert w2.workbench.pending_session is None
    assert len(w2.model.landmarks) == 2 and "not the autosave's" not in w2.banner.text


@pytest.mark.gui
def test_the_confidence_of_a_new_map_is_computed_while_the_previous_maps_runs(qtbot, window, tmp_path):
    # A request for the shown map's confidence while the previous map's was still computing was
    # answered with that task: its result belongs to a map no longer shown and was dropped, so the
    # new map's confidence (its colours, a waiting export) never came.
    _sample_with_map(qtbot, window)
    m, c = window.model, window.app.correction
    first = c.request_confidence()
    assert first is not None and c.tasks.is_running(first)
    m.set_map(np.roll(m.p2p, 1))  # another map, before the first one's confidence arrives
    out = tmp_path / "conf.txt"
    assert window.correction_ui.export_confidence(out) is None
    assert c.confidence_task != first
    qtbot.waitUntil(out.exists, timeout=120000)
    assert c.confidence_of(m.p2p) is not None


@pytest.mark.gui
def test_suggest_for_a_new_map_while_the_previous_maps_suggestions_run(qtbot, window):
    # S pressed while the previous map's suggestions were still computing did nothing: that task's
    # result belongs to a map no longer shown and was dropped, and the new map got none.
    _sample_with_map(qtbot, window)
    m, c = window.model, window.app.correction
    assert c.suggest() is None
    first = c.suggest_task
    assert first is not None and c.tasks.is_running(first)
    m.set_map(np.roll(m.p2p, 1))  # another map, before the first one's suggestions arrive
    assert c.suggest() is None
    assert c.suggest_task is not None and c.suggest_task != first
    qtbot.waitUntil(lambda: bool(c.suggestions), timeout=120000)
    assert c._suggest_for() is m.p2p
