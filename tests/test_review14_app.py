"""Round 14's app changes under review (docs/studies/review14.md)."""

from __future__ import annotations


def test_a_rematch_error_arriving_after_another_map_was_shown_does_not_colour_that_map(qtbot, make_window):
    """The re-match posts its map's geodesic errors after the map is shown; they were handed to the error
    colours as the errors of whatever map the model showed by then (``model.p2p``): a map loaded or an
    undo in between was coloured with the re-match's errors (the colours' cache is keyed by the map's id)."""
    import types

    import numpy as np
    from app_fixtures import open_sample_for_ifm

    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    m.add_landmark(m.gt.source_for_target(900), 900)
    qtbot.waitUntil(lambda: c.last_job is not None and "full" in c.last_job.error and not c.running, timeout=600000)
    job = c.last_job
    rematched = np.asarray(m.p2p).copy()
    other = np.roll(rematched, 7)
    m.set_map(other, "another map")  # e.g. File > Load map while the errors were computed
    w.app.colouring.errors = None
    stale = np.full(m.gt.n_rows, 0.123)
    c.job = job  # the worker posts the errors before it ends: the job is still the current one then
    try:
        assert c._mine(job)
        c._apply_errors(job, types.SimpleNamespace(stage=job.stages[-1], p2p=rematched), stale)
    finally:
        c.job = None
    shown = w.app.colouring.errors
    assert shown is None or shown.key[0] != id(m.p2p), "the re-match's errors were given to another map"
