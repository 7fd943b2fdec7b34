"""Round 14 fixes in the app (docs/studies/fix14.md): defects that rounds 12-13's reviews noticed and left."""

from __future__ import annotations

from pathlib import Path

import pytest
from app_fixtures import open_and_wait


def test_a_session_of_two_vts_ground_truth_files_restores_them(qtbot, make_window, mesh_pair, tmp_path):
    """The app's session recorded None for two-file .vts ground truth, so reopening it lost the ground truth."""
    from corrkit.export import read_session

    vs, vt = mesh_pair.vts
    w1 = make_window()
    open_and_wait(qtbot, w1, mesh_pair.source, mesh_pair.target, gt=[vs, vt])
    rows = w1.model.gt.n_rows
    w1.model.set_map(mesh_pair.perm.copy(), "exact")
    path = w1.workbench.save_session(tmp_path / "s.json")
    assert read_session(path).ground_truth == (vs.resolve(), vt.resolve())
    w2 = make_window()
    w2.workbench.open_session(path)
    qtbot.waitUntil(lambda: not w2.loading, timeout=60000)
    assert w2.model.gt is not None and w2.model.gt.n_rows == rows
    assert [Path(p) for p in w2.workbench.loader.gt_paths] == [vs.resolve(), vt.resolve()]


def test_a_landmark_file_that_fails_keeps_the_pair_and_says_why_in_the_banner(qtbot, make_window, mesh_pair,
                                                                             dialogs, tmp_path):
    """A landmark file given with the pair that failed to open failed the whole load: the meshes were not
    opened, so the user had to open the pair again without it and then load a corrected file."""
    bad = tmp_path / "bad.txt"
    bad.write_text("1 1\n2 99999\n")
    w = make_window()
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target, landmarks=[bad])
    assert w.model.has_pair and w.model.landmarks == []
    assert "critical" not in dialogs.kinds()
    assert "Landmarks not loaded" in w.banner.text and "99999" in w.banner.text and "bad.txt" in w.banner.text
    good = tmp_path / "good.txt"
    good.write_text("1 1\n2 2\n")
    w.files.load_landmarks([good])
    assert len(w.model.landmarks) == 2


def _idle(w) -> bool:
    return not w.loading and not w.busy and w.workbench.idle and not w.app.correction.running


def test_a_rematchs_shape_warnings_reach_the_banner(qtbot, make_window, monkeypatch):
    """The re-match's ShapeWarning (app13: "90 % of the area, matched as complete") went to stderr only."""
    import warnings

    from app_fixtures import open_sample_for_ifm

    from corrkit.errors import ShapeWarning
    from corrkit.rematch import PairSession

    original = PairSession.rematch

    def warning_rematch(self, *args, **kwargs):
        warnings.warn(ShapeWarning("one shape has 90 % of the other's area ... matched as complete"), stacklevel=2)
        yield from original(self, *args, **kwargs)

    monkeypatch.setattr(PairSession, "rematch", warning_rematch)
    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    c = w.app.correction
    w.actions["rematch_now"].trigger()
    qtbot.waitUntil(lambda: c.last_job is not None and _idle(w), timeout=600000)
    assert "matched as complete" in w.banner.text and "Re-matched, with 1 note" in w.banner.text
    assert any("matched as complete" in t for level, t in w.messages if level == "warning")


def test_thread_warnings_takes_only_its_own_threads_warnings():
    """The collector must not take another thread's warnings (catch_warnings would: it is process-global)."""
    import threading
    import warnings

    from corrkit.thread_warnings import thread_warnings

    seen: list[str] = []
    with warnings.catch_warnings(record=True) as outside:
        warnings.simplefilter("always")
        with thread_warnings() as mine:
            warnings.warn("on the worker", stacklevel=1)
            t = threading.Thread(target=lambda: warnings.warn("on another thread", stacklevel=1))
            t.start()
            t.join()
            seen = list(mine)
    assert seen == ["on the worker"]
    assert [str(x.message) for x in outside] == ["on another thread"]


def test_a_rematch_with_ground_truth_reports_the_mean_error_over_every_row(qtbot, make_window):
    """With ground truth loaded, a re-match reported the mean confidence but not the mean error, which a Run
    reports (the mean over every ground-truth row)."""
    import numpy as np
    from app_fixtures import open_sample_for_ifm

    from corrkit.evaluation import geodesic_errors

    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    j = 900
    m.add_landmark(m.gt.source_for_target(j), j)
    qtbot.waitUntil(lambda: c.last_job is not None and _idle(w), timeout=600000)
    qtbot.wait(50)
    job = c.last_job
    expected = float(np.mean(geodesic_errors(m.p2p, m.gt.source, m.gt.target, m.source)))
    print(f"re-match mean error {job.error['full']:.4f}, corrkit.evaluation {expected:.4f}")
    assert job.error["full"] == pytest.approx(expected, rel=0.05)  # heat method vs exact rows
    assert f"mean error {job.error['full']:.4f}" in w.result_label.toolTip()


def test_turning_landmark_mode_off_replaces_the_previous_status(qtbot, window, mesh_pair):
    """Toggling landmark mode off left the previous status ("Cancelled.", or "Landmark mode: click …")."""
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    window.actions["landmark_mode"].setChecked(True)
    window.interaction.escape()
    assert window.status_label.text() == "Cancelled."
    window.actions["landmark_mode"].setChecked(False)
    assert "Landmark mode off" in window.status_label.text()
