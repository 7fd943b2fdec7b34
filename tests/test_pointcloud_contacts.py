"""Point clouds where two parts of the surface touch: normals given with the cloud keep them apart."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from corrkit.shape import Shape


def _facing_sheets(gap_in_spacings: float = 0.3) -> tuple[np.ndarray, np.ndarray, int]:
    """Two jittered 21 x 21 grids (spacing 0.05) ``gap_in_spacings`` spacings apart, facing each
    other as two touching body parts do: the lower one's normals point up, the upper one's down."""
    u = np.linspace(0.0, 1.0, 21)
    X, Y = np.meshgrid(u, u)
    rng = np.random.default_rng(0)
    sheets = []
    for _ in range(2):  # independent jitter: the two samplings do not line up
        s = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
        s[:, :2] = np.clip(s[:, :2] + rng.uniform(-0.01, 0.01, (len(s), 2)), 0, 1)
        sheets.append(s)
    P = np.vstack([sheets[0], sheets[1] + [0.0, 0.0, gap_in_spacings * 0.05]])
    half = len(sheets[0])
    N = np.vstack([np.tile([0.0, 0.0, 1.0], (half, 1)), np.tile([0.0, 0.0, -1.0], (half, 1))])
    return P, N, half


def test_sheets_a_third_of_a_spacing_apart_couple_without_oriented_normals():
    """The tilt filter alone cannot part layers closer than a spacing: their points lie in each
    other's tangent planes. (What the normals given with a cloud change: next test.)"""
    from corrkit.pointcloud import surface_point_cloud_laplacian

    P, N, half = _facing_sheets()
    W, _ = surface_point_cloud_laplacian(P, N)
    assert abs(W[:half, half:]).sum() > 0.1 * abs(W[:half, :half]).sum() / 2


def test_given_normals_keep_touching_sheets_apart():
    P, N, half = _facing_sheets()
    s = Shape(P, None, "sheets", normals=N)
    W, A = s.laplacian
    assert abs(W[:half, half:]).sum() == 0
    evals = np.sort(sla.eigsh(W, 3, A, sigma=-1e-3)[0])
    assert abs(evals[0]) < 1e-8 and abs(evals[1]) < 1e-8 and evals[2] > 1.0  # two pieces, each smooth
    assert abs(A.diagonal()[:half].sum() - 1.0) < 0.03  # each sheet keeps its own area
    # Without the filter the same shape's sheets are coupled, so the filter is what parts them.
    from corrkit import pointcloud as pc

    old = pc.GIVEN_NORMAL_AGREEMENT
    try:
        pc.GIVEN_NORMAL_AGREEMENT = None
        W0, _ = Shape(P, None, "sheets", normals=N).laplacian
    finally:
        pc.GIVEN_NORMAL_AGREEMENT = old
    assert abs(W0[:half, half:]).sum() > 0


def test_given_normals_are_part_of_the_cache_key():
    P, N, _ = _facing_sheets()
    plain, given = Shape(P, None, "a"), Shape(P, None, "a", normals=N)
    flipped = Shape(P, None, "a", normals=-N)
    assert len({plain.content_key, given.content_key, flipped.content_key}) == 3
    assert given.content_key == Shape(P.copy(), None, "b", normals=N.copy()).content_key


def test_normals_with_random_signs_are_not_used_to_part_surfaces():
    """A file's normals that are not oriented (random signs) would shred the surface under the
    agreement filter; corrkit says so and keeps the tilt filter alone."""
    import pytest
    from meshes import fibonacci_sphere

    from corrkit.errors import ShapeWarning
    from corrkit.pointcloud import surface_point_cloud_laplacian

    P = fibonacci_sphere(2000)
    signs = np.where(np.random.default_rng(1).uniform(size=len(P)) < 0.5, -1.0, 1.0)
    with pytest.warns(ShapeWarning, match="not consistently oriented"):
        W, _ = Shape(P, None, "sphere", normals=P * signs[:, None]).laplacian
    W0, _ = surface_point_cloud_laplacian(P, P * signs[:, None])
    assert abs(W - W0).max() == 0  # the same as without the filter
    # Outward (or all inward) normals are oriented: no warning, and the filter keeps the sphere whole.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ShapeWarning)
        for sign in (1.0, -1.0):
            W1, A1 = Shape(P, None, "sphere", normals=sign * P).laplacian
            assert abs(A1.diagonal().sum() - 4 * np.pi) < 0.05 * 4 * np.pi
            assert np.sort(sla.eigsh(W1, 2, A1, sigma=-1e-3)[0])[1] > 1.0  # one piece


def test_a_cloud_on_a_line_is_refused_with_what_to_do():
    """No local triangulation exists on collinear points: a ShapeError that says why and what to do."""
    from corrkit.errors import ShapeError
    from corrkit.pointcloud import surface_point_cloud_laplacian

    P = np.c_[np.linspace(0.0, 1.0, 50), np.zeros(50), np.zeros(50)]
    with pytest.raises(ShapeError) as err:
        surface_point_cloud_laplacian(P, np.tile([0.0, 0.0, 1.0], (50, 1)))
    text = str(err.value)
    assert "no surface neighbourhoods" in text and "line" in text and "samples a surface" in text
