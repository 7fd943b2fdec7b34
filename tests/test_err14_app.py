"""err14 in the app: one error computation per map. The re-match's errors colour its map (the error
colours wait for them), errors are kept per map (undo shows them again), a cancelled re-match's errors
are never shown (docs/studies/err14.md)."""

from __future__ import annotations

import threading

import numpy as np
import pytest


def _settings():
    from corrkit_app.run_settings import RunSettings

    return RunSettings("fmap", {}, "ifm", {"k_max": 20}, "ifm (k_max=20)")


@pytest.fixture
def counted(monkeypatch):
    """``map_errors`` counting its calls per map content, and a switch that holds every call."""
    import corrkit_app.geodesic as geo

    real = geo.map_errors
    calls: dict[bytes, int] = {}
    hold = threading.Event()

    def counting(source, gs, gt, p2p, *args, progress=None, **kwargs):
        key = np.asarray(p2p).tobytes()
        calls[key] = calls.get(key, 0) + 1
        while hold.is_set():
            if progress is not None:
                progress(0.0)  # (raises once the task is cancelled)
            threading.Event().wait(0.01)
        return real(source, gs, gt, p2p, *args, progress=progress, **kwargs)

    monkeypatch.setattr(geo, "map_errors", counting)
    return calls, hold


@pytest.fixture
def torus_model(mesh_pair, app_env):
    """A Qt-free AppModel on the torus pair with its dense ground truth, re-matching on, error colours."""
    from corrkit_app.app_model import AppModel
    from corrkit_app.dispatch import CallQueue

    q = CallQueue()
    app = AppModel(q, eigen_k=0, auto_rematch=True)
    app.correction.settings_provider = _settings
    app.loader.open_pair(mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    assert q.wait_until(lambda: not app.loader.loading, 60)
    yield app, q
    app.shutdown()


def _shown_errors_are_of_the_map_shown(app) -> None:
    from corrkit_app.geodesic import map_errors_per_map

    m, ev = app.session, app.colouring.errors
    assert ev is not None and ev.key == (id(m.display_map), id(m.gt))
    assert np.array_equal(ev.errors, map_errors_per_map(m.source, m.gt.source, m.gt.target, m.display_map),
                          equal_nan=True)


def _add_landmark(m, j: int) -> None:
    m.add_landmark(m.gt.source_for_target(j), j)


def test_a_rematch_computes_its_map_errors_once_for_the_result_line_and_the_colours(torus_model, counted):
    app, q = torus_model
    calls, _ = counted
    m, c, col = app.session, app.correction, app.colouring
    col.set_mode("error")  # the ground truth's own map first
    assert q.wait_until(lambda: col.errors is not None, 120)
    _add_landmark(m, 10)
    assert q.wait_until(lambda: c.last_job is not None and not c.running and col.error_task is None, 600)
    q.process(0.1)
    job = c.last_job
    assert "full" in job.error  # the result line's mean error
    assert max(calls.values()) == 1 and np.asarray(m.p2p).tobytes() in calls  # each map once
    _shown_errors_are_of_the_map_shown(app)
    assert col.errors.mean == pytest.approx(job.error["full"], rel=1e-12)


def test_colours_switched_on_later_reuse_the_rematch_errors_and_follow_the_map_after_undo(torus_model, counted):
    app, q = torus_model
    calls, _ = counted
    m, c, col = app.session, app.correction, app.colouring
    _add_landmark(m, 10)
    assert q.wait_until(lambda: c.last_job is not None and not c.running, 600)
    q.process(0.1)
    first = m.p2p
    col.set_mode("error")  # the re-match computed this map's errors: none computed now
    assert col.error_task is None and calls[np.asarray(first).tobytes()] == 1
    _shown_errors_are_of_the_map_shown(app)
    _add_landmark(m, 200)
    assert q.wait_until(lambda: c.last_job.key == c.landmark_key() and not c.running and col.error_task is None,
                        600)
    q.process(0.1)
    second = m.p2p
    assert second is not first
    _shown_errors_are_of_the_map_shown(app)
    m.undo_stack.undo()  # the first map comes back, and with it its errors (kept, not computed again)
    q.process(0.1)
    assert m.p2p is first and col.error_task is None
    _shown_errors_are_of_the_map_shown(app)
    m.undo_stack.redo()
    q.process(0.1)
    assert m.p2p is second
    _shown_errors_are_of_the_map_shown(app)
    assert max(calls.values()) == 1


def test_a_cancelled_rematch_shows_no_stale_errors(torus_model, counted):
    app, q = torus_model
    calls, hold = counted
    m, c, col = app.session, app.correction, app.colouring
    col.set_mode("error")
    assert q.wait_until(lambda: col.errors is not None, 120)
    hold.set()  # every error computation waits
    _add_landmark(m, 10)
    assert q.wait_until(lambda: c.job is not None and "full" in c.job.stages, 600)
    job = c.job
    assert c.errors_due(m.p2p) and col.errors is None  # the colours wait for the re-match's errors
    c.cancel()  # before its errors came
    q.process(0.2)
    hold.clear()
    assert q.wait_until(lambda: col.error_task is None and col.errors is not None, 120)
    q.process(0.2)
    assert job.error == {}  # the cancelled re-match reported no error
    _shown_errors_are_of_the_map_shown(app)  # the colours computed the map shown's (after the cancel)


@pytest.mark.gui
def test_the_window_result_line_and_error_legend_quote_the_same_errors(qtbot, make_window, mesh_pair, counted):
    from app_fixtures import open_and_wait

    calls, _ = counted
    w = make_window(auto_rematch=True)
    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    panel = w.workbench.panel
    assert panel.refiner_chooser.select("ifm")
    chosen = panel.refiner_chooser.current()
    chosen.form.set_values({**chosen.overrides, "k_max": 20})
    w.set_color_mode("error")
    m, c = w.model, w.app.correction
    qtbot.waitUntil(lambda: w.app.colouring.errors is not None, timeout=120000)
    _add_landmark(m, 10)
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running and w.app.colouring.error_task is None
                    and not w.busy, timeout=600000)
    qtbot.wait(50)
    mean = c.last_job.error["full"]
    assert f"mean error {mean:.4f}" in w.result_label.toolTip()
    assert f"(mean {mean:.4f} over" in w.colouring.legend()[1]
    assert max(calls.values()) == 1


def test_errors_of_a_ground_truth_replaced_during_the_rematch_are_not_shown(torus_model, counted, mesh_pair,
                                                                           tmp_path):
    app, q = torus_model
    _, hold = counted
    m, c, col = app.session, app.correction, app.colouring
    col.set_mode("error")
    assert q.wait_until(lambda: col.errors is not None, 120)
    other = mesh_pair.perm.copy()
    other[:100] = np.roll(other[:100], 7)  # another ground truth with as many rows
    path = tmp_path / "other_gt.txt"
    np.savetxt(path, other, fmt="%d", header="index-base: 0", comments="# ")
    hold.set()
    _add_landmark(m, 10)
    assert q.wait_until(lambda: c.job is not None and "full" in c.job.stages, 600)
    app.loader.load_ground_truth([path])  # while the re-match's errors (against the first) are due
    assert not c.errors_due(m.p2p)
    hold.clear()
    assert q.wait_until(lambda: not c.running and col.error_task is None and col.errors is not None, 600)
    q.process(0.2)
    _shown_errors_are_of_the_map_shown(app)  # against the ground truth loaded now
