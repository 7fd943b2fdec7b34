"""The app's ground truth from a map file with -1 lines (round-12 new-user pass, docs/studies/users12.md)."""

from __future__ import annotations

import numpy as np
import pytest


def test_ground_truth_map_lines_without_counterpart_have_no_error(app_model, mesh_pair, tmp_path):
    """A -1 line (no counterpart) became a ground-truth row pointing at source vertex -1: the error
    colours never came, and a pick there waited for an error forever."""
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import geodesic_solver

    app, q = app_model
    app.loader.open_pair(mesh_pair.source, mesh_pair.target)
    assert q.wait_until(lambda: not app.loader.loading, 60)
    holed = mesh_pair.perm.copy()
    holed[::2] = -1
    path = tmp_path / "gt_holed.txt"
    np.savetxt(path, holed, fmt="%d")
    app.loader.load_ground_truth([path])
    m, c = app.session, app.colouring
    assert m.gt.n_rows == int((holed >= 0).sum()) and (m.gt.source >= 0).all()
    assert m.gt.source_for_target(int(m.gt.target[0])) is not None
    unmatched_target = int(np.flatnonzero(holed < 0)[0])
    assert m.gt.source_for_target(unmatched_target) is None  # the torus files load unchanged: file = cleaned
    wrong = np.roll(mesh_pair.perm, 4)
    m.set_map(wrong, "rolled")
    c.set_mode("error")
    assert q.wait_until(lambda: c.errors is not None, 60)
    rows = geodesic_errors(wrong, m.gt.source, m.gt.target, distances=geodesic_solver(m.source), area=m.source.area)
    assert c.errors.mean == pytest.approx(rows.mean()) and c.errors.count == m.gt.n_rows
