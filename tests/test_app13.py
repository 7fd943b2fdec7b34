"""Findings of round 13's new-user pass through the app's correction loop (docs/studies/app13.md),
each checked in the real window; each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait, open_sample_for_ifm

pytestmark = pytest.mark.usefixtures("warm_sample_cache")  # (the tests are about the window)


def _count_tasks(w) -> list[str]:
    """Record the name of every task the window's task runner starts from now on."""
    tasks, started = w.app.tasks, []
    start = tasks.start

    def recording(fn, name, *args, **kwargs):
        started.append(name)
        return start(fn, name, *args, **kwargs)

    tasks.start = recording
    return started


def _idle(w) -> bool:
    return not w.loading and not w.busy and w.workbench.idle and not w.app.correction.running


def _run_in_confidence_colours(qtbot, make_window):
    """A window with automatic re-match, the sample pair run with IFM, shown in confidence colours."""
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    w.workbench.run()
    qtbot.waitUntil(lambda: _idle(w) and w.model.p2p is not None, timeout=600000)
    w.set_color_mode("confidence")
    qtbot.waitUntil(lambda: _idle(w) and w.app.correction.confidence_of(w.model.p2p) is not None, timeout=600000)
    return w


@pytest.mark.gui
def test_confidence_colours_take_the_workers_confidence_and_compute_none_twice(qtbot, make_window):
    # In confidence colours, every map a run step or a re-match showed started a second confidence
    # computation of its own (1.4 s at 5k on fresh shapes, competing with the run for the cores), and
    # the colours and legend then showed that one: "mean 0.63" in the legend beside "mean confidence
    # 0.65" in the re-match's result line, for the same map.
    w = _run_in_confidence_colours(qtbot, make_window)
    m, c = w.model, w.app.correction
    started = _count_tasks(w)
    w.workbench.run()  # a run in confidence colours: each step's confidence comes from the run's worker
    qtbot.waitUntil(lambda: _idle(w), timeout=600000)
    assert "confidence" not in started
    run_conf = w.workbench.controller.last.confidence
    assert c.confidence_of(m.p2p) is run_conf
    j = 900
    m.add_landmark(m.gt.source_for_target(j), j)  # a re-match: its worker computes each map's confidence
    qtbot.waitUntil(lambda: c.last_job is not None and _idle(w), timeout=600000)
    qtbot.wait(50)
    assert "confidence" not in started
    job = c.last_job
    shown = c.confidence_of(m.p2p)
    assert shown is not None and f"{shown.mean():.2f}" == f"{job.confidence['full']:.2f}"
    assert f"mean {shown.mean():.2f}," in w.colouring.legend()[1]
    assert f"mean confidence {shown.mean():.2f}" in w.result_label.toolTip()


@pytest.mark.gui
def test_a_cancelled_rematch_still_gets_its_shown_maps_confidence_colours(qtbot, make_window):
    # The re-match's worker is trusted with the confidence of the map it shows; when it is cancelled
    # before that arrives, the colours must not wait for it forever.
    w = _run_in_confidence_colours(qtbot, make_window)
    m, c = w.model, w.app.correction
    shown_before = m.p2p
    j = 900
    m.add_landmark(m.gt.source_for_target(j), j)
    job = c.job
    qtbot.waitUntil(lambda: job.stages != [] or not c.running, timeout=600000)
    c.cancel()
    qtbot.waitUntil(lambda: _idle(w), timeout=600000)
    assert m.p2p is not shown_before
    qtbot.waitUntil(lambda: c.confidence_of(m.p2p) is not None, timeout=600000)
    assert "mean " in w.colouring.legend()[1]


@pytest.mark.gui
def test_undo_and_redo_say_what_they_did_and_which_map_is_shown(qtbot, make_window):
    # After Ctrl+Z the status bar still said "Map updated. …" and the result line "Re-matched with
    # the full method (ifm): mean confidence 0.65 (was 0.57)", about the map the undo took away.
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    w.actions["rematch_now"].trigger()
    qtbot.waitUntil(lambda: c.last_job is not None and _idle(w), timeout=600000)
    before = c.confidence_of(m.p2p)
    j = 900
    m.add_landmark(m.gt.source_for_target(j), j)
    job = c.job
    qtbot.waitUntil(lambda: c.last_job is job and _idle(w), timeout=600000)
    qtbot.wait(50)
    after = c.confidence_of(m.p2p)
    edit = m.undo_stack.undo_text()
    w.actions["undo"].trigger()
    qtbot.wait(50)
    assert not c.running
    line = w.status_label.text()
    assert line.startswith(f"Undid “{edit}”") and f"mean confidence {before.mean():.2f}" in line
    assert "the one made for these landmarks" in line
    assert w.result_label.toolTip() == line and "Re-matched" not in w.result_label.toolTip()
    w.actions["redo"].trigger()
    qtbot.wait(50)
    line = w.status_label.text()
    assert line.startswith(f"Redid “{edit}”") and f"mean confidence {after.mean():.2f}" in line


@pytest.mark.gui
def test_a_narrow_windows_progress_bar_holds_no_text_it_cannot_show(qtbot, make_window):
    # At 1000 px the progress bar is squeezed beside the result line; its text ("Eigenbases of
    # tr_reg_012 and tr_reg_047…") was wrapped into an unreadable box. The message on the left
    # already says what runs; the bar shows how far it is, as a percentage when that is known.
    w = make_window()
    w.resize(1000, 650)
    w.show_result("Run 1 finished after 17 steps (k = 100); mean error 0.0049, CQC AUC 0.980.")
    text = "Eigenbases of tr_reg_012 and tr_reg_047 (k=100)…"
    for fraction in (-1.0, 0.25):
        w.status_bar.show_progress(text, fraction)
        qtbot.wait(20)
        bar = w.progress
        shown = bar.text() if bar.isTextVisible() else ""
        assert bar.fontMetrics().horizontalAdvance(shown) <= bar.width() - 8
        assert w.status_label.text() == text and bar.toolTip() == text
    assert w.progress.text() == "25%"


@pytest.mark.gui
def test_the_window_fits_a_1000_by_650_screen_area(qtbot, make_window):
    # The pipeline dock's minimum height (two parameter forms of at least 120 px each, and the
    # buttons) held the window at 687 px or more: it did not fit a 1280x720 screen with a panel.
    w = make_window()
    w.resize(1000, 650)
    qtbot.wait(20)
    assert w.height() <= 650 and w.width() <= 1000
    panel = w.workbench.panel
    for chooser in (panel.init_chooser, panel.refiner_chooser):
        assert chooser.scroll.height() >= 60  # a few parameter rows stay visible, the rest scroll


@pytest.mark.gui
def test_suggest_frames_the_maps_current_match_on_the_source(qtbot, make_window):
    # With linked cameras the source view took the target's turn: in another pose that showed some
    # other part of the body (the true match of 11 of 30 suggestions on 6 FAUST_r training pairs was
    # not in the source view). Now the source view looks at where the map sends the suggested point.
    import math

    from corrkit.suggest import RADIUS

    w = make_window()
    open_sample_for_ifm(qtbot, w)
    m = w.model
    w.workbench.run()
    qtbot.waitUntil(lambda: _idle(w) and m.p2p is not None, timeout=600000)
    assert w.actions["link"].isChecked()
    w.correction_ui.suggest_landmark()
    qtbot.waitUntil(lambda: w.interaction.suggested is not None, timeout=600000)
    j = w.interaction.suggested
    s = int(m.p2p[j])
    src, tgt = w.views
    V = src.vertices
    extent = RADIUS * math.sqrt(m.source.area)
    centre = V[np.linalg.norm(V - V[s], axis=1) <= 1.5 * extent].mean(axis=0)
    assert np.allclose(src.camera.center, centre)
    assert s in set(src.visible_vertices().tolist())
    # the target view still frames the suggestion itself
    Vt = tgt.vertices
    et = RADIUS * math.sqrt(m.target.area)
    assert np.allclose(tgt.camera.center, Vt[np.linalg.norm(Vt - Vt[j], axis=1) <= 1.5 * et].mean(axis=0))


@pytest.mark.gui
def test_a_one_based_landmark_file_can_be_read_in_the_app(qtbot, make_window, dialogs, tmp_path):
    # A 1-based pair file (a MATLAB export) was refused with "read it with --landmarks-one-based",
    # a switch the app does not have: the file could not be loaded at all. Now the app asks.
    from PySide6.QtWidgets import QMessageBox

    from corrkit.samples import sample_pair

    files = sample_pair()
    w = make_window()
    open_and_wait(qtbot, w, files["source"], files["target"])
    m = w.model
    n_s, n_t = m.source.n_file_vertices, m.target.n_file_vertices
    one = tmp_path / "lm_1based.txt"
    one.write_text(f"1 1\n{n_s} 7\n300 {n_t}\n")
    dialogs.answers = [QMessageBox.StandardButton.Yes]
    w.files.load_landmarks([one])
    assert [k for k, _ in dialogs.calls] == ["question"] and "looks 1-based" in dialogs.calls[0][1]
    assert [(lm.source, lm.target) for lm in m.landmarks] == [(0, 0), (n_s - 1, 6), (299, n_t - 1)]
    assert "read as 1-based" in w.status_label.text()
    # declined: the error, and the landmarks stay
    dialogs.calls.clear()
    dialogs.answers = [QMessageBox.StandardButton.No]
    w.files.load_landmarks([one])
    assert [k for k, _ in dialogs.calls] == ["question", "critical"] and len(m.landmarks) == 3
    # a file that is simply out of range is refused without a question
    dialogs.calls.clear()
    bad = tmp_path / "lm_bad.txt"
    bad.write_text(f"1 1\n{n_s + 5} 7\n")
    w.files.load_landmarks([bad])
    assert [k for k, _ in dialogs.calls] == ["critical"] and len(m.landmarks) == 3


@pytest.mark.gui
def test_a_views_title_stays_legible_over_a_shape_that_reaches_the_top(qapp):
    # In a 1000x650 window a tall body fills its narrow pane to the top, and the title's second
    # line ("4998 vertices") ran through the head. Each title text now sits on a light box.
    from PySide6.QtGui import QColor, QImage, QPainter

    from corrkit_app.view_overlay import draw_title

    img = QImage(200, 60, QImage.Format.Format_RGB32)
    img.fill(QColor(0, 0, 0))  # a dark shape under the whole title area
    p = QPainter(img)
    draw_title(p, "Source: tr_reg_012.off", "4998 vertices", 200, 150)
    fm = p.fontMetrics()
    p.end()
    for y0, text in ((6, "Source: tr_reg_012.off"), (6 + fm.lineSpacing() + 2, "4998 vertices")):
        x1 = 8 + fm.horizontalAdvance(text)
        rows = range(y0 + 1, y0 + fm.height() - 1)
        bright = [img.pixelColor(x, y).lightnessF() > 0.6 for x in range(8, x1) for y in rows]
        assert np.mean(bright) > 0.5, text


@pytest.mark.gui
def test_undoing_the_first_landmark_says_the_map_shown_was_made_without_landmarks(qtbot, make_window):
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    m.restore_landmarks([], [], None)
    w.workbench.run()
    qtbot.waitUntil(lambda: _idle(w) and m.p2p is not None, timeout=600000)
    w.set_color_mode("confidence")
    qtbot.waitUntil(lambda: _idle(w) and c.confidence_of(m.p2p) is not None, timeout=600000)
    before = c.confidence_of(m.p2p)
    m.add_landmark(m.gt.source_for_target(900), 900)
    qtbot.waitUntil(lambda: c.last_job is not None and _idle(w), timeout=600000)
    w.actions["undo"].trigger()
    qtbot.wait(50)
    assert not m.landmarks
    assert w.status_label.text() == ("Undid “add landmark 1”: the map shown is the one made for no landmarks, "
                                     f"mean confidence {before.mean():.2f}.")


@pytest.mark.gui
def test_a_single_vts_file_as_ground_truth_is_refused_as_such(qtbot, make_window, dialogs, tmp_path):
    # One .vts chosen in File > Load ground truth was read as a map: "has 5000 entries but the
    # target mesh has 1634 vertices. A map has one line per target vertex".
    from corrkit.samples import sample_pair

    vts = tmp_path / "tr_reg_012.vts"
    vts.write_text("".join(f"{k % 1000 + 1}\n" for k in range(5000)))
    files = sample_pair()
    w = make_window()
    open_and_wait(qtbot, w, files["source"], files["target"], gt=[files["gt"]])
    gt = w.model.gt
    w.files.load_ground_truth([vts])
    qtbot.wait(20)
    kinds = [k for k, _ in dialogs.calls]
    assert kinds == ["critical"] and "a .vts file alone is not ground truth" in dialogs.calls[0][1]
    assert "together" in dialogs.calls[0][1] and w.model.gt is gt
