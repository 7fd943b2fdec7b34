"""The tangent-plane coordinates shared by the point-cloud Laplacian and the one-ring triangles (review14)."""

from __future__ import annotations

import numpy as np

from corrkit.pointcloud import tangent_coordinates


def test_tangent_coordinates_of_a_plane_keep_every_offset_and_its_orientation():
    """Points of the plane z = 1 with normals +z (any length): each neighbour's 2-D coordinates are its
    in-plane offset rotated, so lengths and the signed angles between any two offsets are kept."""
    rng = np.random.default_rng(3)
    P = np.c_[rng.uniform(-1, 1, (40, 2)), np.ones(40)]
    normals = np.tile([0.0, 0.0, 1.0], (40, 1)) * rng.uniform(0.5, 3.0, (40, 1))
    idx = rng.integers(0, 40, (40, 6))
    uv = tangent_coordinates(P, normals, idx)
    D = P[idx] - P[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(uv, axis=-1), np.linalg.norm(D, axis=-1), atol=1e-12)
    cross_uv = uv[:, 0, 0, None] * uv[:, 1:, 1] - uv[:, 0, 1, None] * uv[:, 1:, 0]
    cross_3d = D[:, 0, 0, None] * D[:, 1:, 1] - D[:, 0, 1, None] * D[:, 1:, 0]
    np.testing.assert_allclose(cross_uv, cross_3d, atol=1e-12)
