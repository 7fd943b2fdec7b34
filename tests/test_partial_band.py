"""The re-match of a partial target's vertices near its cut (:mod:`corrkit.partial_band`).

The bumpy torus cut by a plane to 70 % of its area (``cut_pair``, ``tests/partial_fixtures.py``; the
cut keeps the index map to the full shape, the ground truth; mean edge length about 0.041
sqrt(area)). Errors are geodesic distances on the full shape in units of sqrt(area).
"""

from __future__ import annotations

import warnings

import numpy as np
from meshes import grid

from corrkit.partial_band import boundary_distance, boundary_rematch
from corrkit.shape import Shape


def test_the_boundary_distance_of_a_square_grid_is_the_distance_to_its_nearest_side():
    """On a 21 x 21 grid of the unit square, each vertex's distance to the boundary is
    ``min(x, 1 - x, y, 1 - y)``: the nearest side is reached along grid edges, so Dijkstra is exact."""
    V, F = grid(21, 21)
    d = boundary_distance(Shape(V, F, "square"))
    x, y = V[:, 0], V[:, 1]
    np.testing.assert_allclose(d, np.minimum.reduce([x, 1 - x, y, 1 - y]), atol=1e-12)


def test_the_boundary_distance_weighs_an_edge_by_its_length_however_its_triangles_are_oriented():
    """Every other triangle of the grid reversed: an inner edge is then listed twice in the same
    direction (as is a non-manifold edge, used by three triangles). Its weight stays its length, so
    the distances are the oriented grid's exactly (a graph that sums repeated entries doubles them)."""
    V, F = grid(21, 21)
    F = F.copy()
    F[::2] = F[::2, ::-1]
    d = boundary_distance(Shape(V, F, "square"))
    x, y = V[:, 0], V[:, 1]
    np.testing.assert_allclose(d, np.minimum.reduce([x, 1 - x, y, 1 - y]), atol=1e-12)


def test_a_closed_mesh_has_no_boundary_and_nothing_is_rematched(cut_pair):
    """The full torus is closed: infinite distances, the map comes back unchanged."""
    full, _, _, _, _ = cut_pair
    assert np.isinf(boundary_distance(full)).all()
    land = np.arange(full.n_vertices)
    out, count = boundary_rematch(full, full, land, 1.0)
    assert count == 0 and np.array_equal(out, land)


def test_a_cut_against_its_full_shape_keeps_the_identity_near_the_cut(cut_pair):
    """From the true map (part vertex i -> kept[i]), the band (the default width, 135 vertices here)
    is re-matched to itself: every vertex within an edge length of its truth, on average within a
    quarter of one, three quarters exactly (measured: 0.74 edge, 0.15 edge, 76 %)."""
    full, part, kept, D, lm = cut_pair
    ratio = part.area / full.area
    out, count = boundary_rematch(part, full, kept, ratio, lm[:, 1], lm[:, 0])
    edge = full.mean_edge_length / np.sqrt(full.area)
    moved = out != kept
    band = boundary_distance(part) < 0.05 * np.sqrt(part.area / ratio)
    assert count > 50 and not moved[~band].any()
    assert D[kept, out].max() < edge, (D[kept, out].max(), edge)
    assert D[kept[band], out[band]].mean() < 0.25 * edge
    assert (out[band] == kept[band]).mean() > 0.7


def test_a_scrambled_band_is_put_back_near_the_truth(cut_pair):
    """The band's matches moved to random vertices two to three edge lengths from their truth (the
    anchors inside keep theirs): the re-match brings the band's mean error under a third of that."""
    full, part, kept, D, lm = cut_pair
    ratio = part.area / full.area
    edge = full.mean_edge_length / np.sqrt(full.area)
    band = boundary_distance(part) < 0.15 * np.sqrt(part.area / ratio)
    rng = np.random.default_rng(1)
    land = kept.copy()
    for i in np.flatnonzero(band):
        ring = np.flatnonzero((D[kept[i]] > 2 * edge) & (D[kept[i]] < 3 * edge))
        land[i] = rng.choice(ring)
    before = D[kept[band], land[band]].mean()
    out, _ = boundary_rematch(part, full, land, ratio, lm[:, 1], lm[:, 0], band=0.15)
    after = D[kept[band], out[band]].mean()
    assert before > 2 * edge
    assert after < before / 3, (before, after, edge)


def test_ifm_on_a_partial_target_reports_the_rematch_and_complete_pairs_are_untouched(cut_pair):
    """``partial_boundary`` (default on) re-matches the cut's band of a partial target after IFM and
    says how many vertices it re-matched; on a complete pair (the torus against itself) the switch
    changes nothing."""
    from corrkit.pipeline import run_match

    full, part, kept, D, lm = cut_pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        on = run_match(full, part, lm, "fmap", None, "ifm", None, threads=1)
        off = run_match(full, part, lm, "fmap", None, "ifm", {"partial_boundary": False}, threads=1)
        lm_full = np.stack([lm[:, 0], lm[:, 0]], axis=1)
        whole_on = run_match(full, full, lm_full, "fmap", None, "ifm", None, threads=1)
        whole_off = run_match(full, full, lm_full, "fmap", None, "ifm", {"partial_boundary": False}, threads=1)
    assert on.final.info.get("boundary_rematched", 0) > 0
    assert "boundary_rematched" not in off.final.info
    edge = full.mean_edge_length / np.sqrt(full.area)
    assert D[kept, on.p2p].mean() < edge
    assert whole_on.final.info.get("partial") is None
    assert np.array_equal(whole_on.p2p, whole_off.p2p)
