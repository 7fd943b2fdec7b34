"""The round-17 ratio study's helpers (``benchmarks/ratio17_density.py``, ``ratio17_rerun.py``) on a flat
grid, where every cover is known in closed form."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

H = 0.1  # the grid's spacing
EPS = 1e-9


@pytest.fixture(scope="module")
def grid():
    """A flat 31 x 21 grid over [-1.5, 1.5] x [-1, 1] (spacing 0.1, area 6), triangulated."""
    xs, ys = np.meshgrid(np.linspace(-1.5, 1.5, 31), np.linspace(-1, 1, 21))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange(xs.size).reshape(xs.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return V, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def band(V: np.ndarray, half_width: float) -> np.ndarray:
    """The vertices of the columns |x| <= half_width (every row)."""
    return np.flatnonzero(np.abs(V[:, 0]) <= half_width + EPS)


def test_an_interior_column_holds_a_thirtieth_of_the_area(grid):
    """Barycentric masses: each interior column of vertices holds height x spacing = 0.2 of the area 6."""
    from ratio17_density import vertex_mass

    V, F = grid
    m = vertex_mass(V, F)
    assert m.sum() == pytest.approx(6.0)
    assert m[band(V, 0.0)].sum() == pytest.approx(0.2)


def test_the_cover_of_a_band_grown_by_k_spacings_is_k_columns_wider(grid):
    """Hits on the 5 columns |x| <= 0.2; within edge-graph distance k h the columns |x| <= 0.2 + k h (axis
    edges are shorter than the diagonals), so the share is (5 + 2k) / 30."""
    from ratio17_density import radius_covers, ring_cover, vertex_mass

    V, F = grid
    m = vertex_mass(V, F)
    hits = band(V, 0.2)
    covers = radius_covers(V, F, m, hits, np.array([0.0, 1.0, 2.0, 3.0]) * H + EPS)
    assert np.allclose(covers, np.array([5, 7, 9, 11]) / 30)
    # edge rings include the diagonal neighbours too, but on columns those are the same columns
    assert ring_cover(F, m, hits, 2) == pytest.approx(9 / 30)


def test_the_extrapolated_cover_of_a_linear_growth_is_its_intercept():
    """Covers on the line 0.3 + 0.5 r read 0.3 at r = 0."""
    from ratio17_density import extrapolated_cover

    r = np.array([0.1, 0.2, 0.3])
    assert extrapolated_cover(0.3 + 0.5 * r, r) == pytest.approx(0.3)


def test_midpoint_subdivision_keeps_the_surface_and_a_radius_cover_its_length(grid):
    """Four times the faces, old vertices first, the same area; the band's old vertices grown by 2 h on the
    split grid cover the fine columns |x| <= 0.35 (15 of spacing h / 2, each 1/60 of the area) and the old rows
    of the columns |x| = 0.4 (half of each: a midpoint row is 2 h + h / 2 from the hits), 16 / 60, where two
    edge rings (now half as long) cover only the fine columns |x| <= 0.3, 13 / 60."""
    from ratio17_density import midpoint_subdivide, radius_covers, ring_cover, vertex_mass

    V, F = grid
    V2, F2, E = midpoint_subdivide(V, F)
    assert len(F2) == 4 * len(F) and np.array_equal(V2[: len(V)], V) and len(V2) == len(V) + len(E)
    m2 = vertex_mass(V2, F2)
    assert m2.sum() == pytest.approx(6.0)
    hits = band(V, 0.2)
    assert radius_covers(V2, F2, m2, hits, np.array([2 * H + EPS]))[0] == pytest.approx(16 / 60)
    assert ring_cover(F2, m2, hits, 2) == pytest.approx(13 / 60)


def test_decimation_keeps_a_flat_grid_area_with_half_the_vertices(grid):
    """Quadric edge collapse of a flat grid with its boundary kept: the area stays 6, about half the vertices."""
    from ratio17_density import decimate, vertex_mass

    V, F = grid
    V2, F2 = decimate(V, F)
    assert vertex_mass(V2, F2).sum() == pytest.approx(6.0)
    assert 0.4 * len(V) <= len(V2) <= 0.65 * len(V)


def test_geo04_reads_its_radius_in_the_source_s_sqrt_area(grid):
    """``geo_cover``'s radius is in sqrt(area) = sqrt(6) units: 0.2 / sqrt(6) covers the band grown by 2 h."""
    from ratio17_rerun import geo_cover

    from corrkit.shape import Shape

    V, F = grid
    M = Shape(V, F, "grid")
    assert geo_cover(M, band(V, 0.2), 2 * H / np.sqrt(6.0) + EPS) == pytest.approx(9 / 30)
    assert geo_cover(M, band(V, 0.2), 0.0) == pytest.approx(5 / 30)
