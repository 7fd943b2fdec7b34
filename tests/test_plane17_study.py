"""The round-17 study's geometry (``benchmarks/plane17_slide.py``, ``plane17_lever.py``,
``plane17_ratio.py``) on a flat grid, where every answer is known in closed form."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture(scope="module")
def grid():
    """A flat 31 x 21 grid over [-1.5, 1.5] x [-1, 1] (spacing 0.1), triangulated, normals +z."""
    from corrkit.shape import Shape

    xs, ys = np.meshgrid(np.linspace(-1.5, 1.5, 31), np.linspace(-1, 1, 21))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange(xs.size).reshape(xs.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return Shape(V, F, "grid")


def test_the_gradient_of_a_linear_function_is_its_direction(grid):
    """f = 2x - y has the constant gradient (2, -1, 0); the unit gradient is (2, -1, 0) / sqrt(5) at
    every vertex (face gradients of a linear function are exact)."""
    from plane17_slide import vertex_gradients

    V = grid.vertices
    g = vertex_gradients(grid, 2 * V[:, 0] - V[:, 1])
    assert np.allclose(g, np.array([2, -1, 0]) / np.sqrt(5), atol=1e-9)


def test_the_signed_distance_to_a_half_plane(grid):
    """Inside = x < 0.05 (the columns x <= 0): the boundary vertices are the columns x = 0 and
    x = 0.1, so the signed distance is (0.05 - x) rounded to the grid, +- half an edge on them; its
    sign tells the sides apart. The distances are the exact Euclidean ones of a flat grid."""
    from plane17_slide import signed_distance
    from scipy.spatial.distance import cdist

    V = grid.vertices
    inside = V[:, 0] < 0.05
    D = cdist(V, V)
    d, bnd = signed_distance(grid, inside, D)
    assert set(np.round(V[bnd, 0], 6)) == {0.0, 0.1}
    h = 0.5 * grid.mean_edge_length
    expected = np.where(inside, -V[:, 0] + h, -(V[:, 0] - 0.1) - h)
    assert np.allclose(d, expected, atol=1e-9)
    assert (np.sign(d) == np.where(inside, 1, -1)).all()


def test_graph_distance_and_image_cover(grid):
    """Along the grid's edges the distance from the column x = -1.5 is x + 1.5; a map that hits every
    vertex covers the whole area, one that hits one column covers that column's mass share, and
    each edge ring around it adds a column on each side."""
    from plane17_lever import graph_distance
    from plane17_ratio import image_cover

    V = grid.vertices
    left = np.flatnonzero(np.isclose(V[:, 0], -1.5))
    assert np.allclose(graph_distance(grid, left), V[:, 0] + 1.5, atol=1e-9)
    assert image_cover(grid, np.arange(grid.n_vertices), 0) == pytest.approx(1.0)
    mid = np.flatnonzero(np.isclose(V[:, 0], 0.0))
    mass = np.asarray(grid.mass)
    for rings in (0, 1, 2):
        cols = np.abs(V[:, 0]) < 0.1 * rings + 0.05
        assert image_cover(grid, mid, rings) == pytest.approx(mass[cols].sum() / mass.sum())


def tube(nx: int = 31, nt: int = 20, h: float = 0.1):
    """A tube (an intrinsically flat cylinder) along x in [-1.5, 1.5], circumference ``nt h``, spacing ``h``."""
    from corrkit.shape import Shape

    r = nt * h / (2 * np.pi)
    x = np.linspace(-1.5, 1.5, nx)
    t = 2 * np.pi * np.arange(nt) / nt
    X, T = np.meshgrid(x, t, indexing="ij")
    V = np.stack([X.ravel(), r * np.cos(T.ravel()), r * np.sin(T.ravel())], axis=1)
    idx = np.arange(nx * nt).reshape(nx, nt)
    nxt = np.roll(idx, -1, axis=1)
    a, b, c, d = idx[:-1].ravel(), nxt[:-1].ravel(), idx[1:].ravel(), nxt[1:].ravel()
    F = np.concatenate([np.stack([a, c, d], 1), np.stack([a, d, b], 1)])
    return Shape(V, F, "tube")


def test_the_slide_correction_undoes_a_uniform_slide_on_a_cylinder():
    """The part is the tube's half x <= 0 (its cut at x = 0), the full shape the tube. A map that slides
    the part's vertices with x >= -0.5 by one ring (0.1) into the cut-away side is moved back by the
    correction (the distance to the far region's image minus the part's own is 0.1 there, 0
    elsewhere; the tube is intrinsically flat, so every distance is exact along its rulings): with no
    smoothing and gain 1 it returns the identity, and moves nothing that was not slid."""
    from plane17_lever import slide_correct

    from corrkit.shape import Shape

    full = tube()
    V, F = full.vertices, np.asarray(full.faces)
    keep = np.flatnonzero(V[:, 0] < 0.05)
    new = -np.ones(len(V), np.int64)
    new[keep] = np.arange(len(keep))
    part = Shape(V[keep], new[F[(new[F] >= 0).all(axis=1)]], "half")
    ratio = part.area / full.area
    unit = np.sqrt(full.area)
    nt = 20
    truth = keep.copy()
    slid = truth.copy()
    near = V[keep, 0] > -0.55
    slid[near] = truth[near] + nt  # the next ring in +x (vertices are numbered ring by ring)
    assert np.allclose(V[slid[near], 0] - V[truth[near], 0], 0.1)
    out, info = slide_correct(part, full, slid, ratio, None, far=0.65 / unit, smooth=0, gain=1.0)
    assert info["moved"] == int(near.sum())
    assert (out == truth).all()
    unchanged, _ = slide_correct(part, full, truth, ratio, None, far=0.65 / unit, smooth=0, gain=1.0)
    assert (unchanged == truth).all()
