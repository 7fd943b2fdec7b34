"""Defects found by review17 in the window (each test failed before its fix)."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait
from workbench_fixtures import choose_refiner, wait_until_idle

pytestmark = pytest.mark.gui


@pytest.mark.parametrize("kept", ["pca12", "gate"])
def test_the_start_hint_goes_when_choose_shows_the_other_match(qtbot, window, clean_clouds, monkeypatch, kept):
    """cloud_normals ``choose`` shows the gate's match step by step, then the PCA of 12's final map when its
    confidence is higher. app17's hint spoke of the gate match's start (step 0) and stayed in the banner
    after the map shown became the other match's, whose start it never saw (a FAUST_r 2000-point cloud
    pair: the gate's start 0.002, the PCA of 12's 0.359). It stays when the gate's map is kept."""
    import corrkit.confidence
    import corrkit.map_scores
    import corrkit.orientation

    monkeypatch.setattr(corrkit.orientation, "gate_neighbours", lambda P, *a, **k: 6)  # two matches
    monkeypatch.setattr(corrkit.confidence, "map_confidence",  # every start looks hopeless
                        lambda source, target, p2p, *args, **kwargs: np.full(len(p2p), 0.05))
    wide_wins = kept == "pca12"
    monkeypatch.setattr(corrkit.map_scores, "probe_confidence",
                        lambda S, T, p2p: 0.9 if (S.normal_neighbours == 12) == wide_wins else 0.1)
    open_and_wait(qtbot, window, *clean_clouds)
    wb = window.workbench
    choose_refiner(window, "zoomout", k_max=30)
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    qtbot.wait(50)
    text = window.banner.text
    assert "PCA of 12 kept" in text if wide_wins else "PCA of 6 kept" in text
    assert ("add 2–3 landmarks (L)" in text) == (not wide_wins)


def test_a_banner_note_wider_than_the_window_can_still_be_read(qtbot):
    """app17 put the banner's text in a scroll area without a horizontal scroll bar and dropped the
    tooltip that held every note: a note with a token wider than the window (a long path, which a
    QLabel cannot wrap) was cut at the window's edge, its end (what is wrong) unreachable."""
    from PySide6.QtWidgets import QVBoxLayout, QWidget

    from corrkit_app.banner import Banner

    host = QWidget()
    qtbot.addWidget(host)
    lay = QVBoxLayout(host)
    banner = Banner()
    lay.addWidget(banner)
    lay.addStretch(1)
    host.resize(1000, 650)
    host.show()
    path = "/data/" + "_".join(f"scan{i:03d}" for i in range(40)) + "/tr_reg_000.vts"  # no space to wrap at
    banner.show_messages("warning", "Session restored, with 1 note:", [f"ground truth gone since the save: {path}"])
    qtbot.wait(50)
    assert host.width() <= 1000
    wide = banner.label.width() > banner.scroll.viewport().width()
    assert not wide or banner.scroll.horizontalScrollBar().isVisible()
    if wide:  # the scroll bar does not hide the text's one line
        assert banner.scroll.viewport().height() >= banner.label.heightForWidth(banner.label.width())


def test_the_first_rematch_of_a_cloud_pair_finds_its_normals_off_the_ui_thread(qtbot, make_window, clean_clouds,
                                                                                monkeypatch):
    """clouds17's re-match matches the shapes of the setting's first match; before any Run the first
    landmark click made them on the UI thread (the noise gate: 0.24 s for two 5,000-point clouds, 0.73 s
    for one of 50,000), freezing the window once per pair."""
    import threading

    import corrkit.orientation

    real, threads = corrkit.orientation.gate_neighbours, []

    def recorded(P, *args, **kwargs):
        threads.append(threading.current_thread() is threading.main_thread())
        return real(P, *args, **kwargs)

    monkeypatch.setattr(corrkit.orientation, "gate_neighbours", recorded)
    w = make_window(auto_rematch=True)
    open_and_wait(qtbot, w, *clean_clouds)
    choose_refiner(w, "zoomout", k_max=30)
    c = w.app.correction
    threads.clear()
    w.model.add_landmark(3, 5)  # a click: one re-match
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running, timeout=600000)
    assert threads and not any(threads)  # the gate ran, on the re-match's worker
    assert c._session.source.normal_neighbours == 6 and w.model.p2p[5] == 3
