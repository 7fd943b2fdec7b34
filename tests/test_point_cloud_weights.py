"""Agreement weights of a point cloud's Laplacian (``corrkit.pointcloud.AGREEMENT_WEIGHTS``, round 12):
edges whose normals disagree or which leave the tangent planes couple their ends less."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from meshes import fibonacci_sphere

from corrkit import pointcloud


def _path_laplacian(n: int) -> sp.csr_matrix:
    """The Laplacian of a path 0 - 1 - ... - n-1 with unit weights."""
    i = np.arange(n - 1)
    A = sp.csr_matrix((np.ones(n - 1), (i, i + 1)), shape=(n, n))
    A = A + A.T
    return (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()


def test_each_edge_is_weighted_by_its_normals_agreement_and_tilt():
    # Three points on the x axis, normals along z; the normal of point 2 turned by 60 degrees about y:
    # edge 0-1 keeps its weight, edge 1-2 loses by the normals' dot product and by its tilt against 2's plane.
    P = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    a = np.radians(60)
    N = np.array([[0.0, 0, 1], [0.0, 0, 1], [np.sin(a), 0, np.cos(a)]])
    W = pointcloud.agreement_weighted(_path_laplacian(3), P, N)
    dot, tilt = np.cos(a), np.sin(a)  # the edge (1, 0, 0) against the normal of 2
    assert W[0, 1] == pytest.approx(-1.0)
    assert W[1, 2] == pytest.approx(-dot * (1 - tilt ** 2))
    assert np.allclose(np.asarray(W.sum(axis=1)).ravel(), 0.0)  # rows still sum to zero
    assert abs(W - W.T).max() == 0


def test_opposite_normals_remove_the_edge():
    P = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    N = np.array([[0.0, 0, 1], [0.0, 0, -1]])
    W = pointcloud.agreement_weighted(_path_laplacian(2), P, N)
    assert abs(W).max() == 0


def test_a_smooth_sphere_keeps_nearly_its_weights_and_its_spectrum():
    P = fibonacci_sphere(1500)
    W0, A = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=0.0)
    W1, _ = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=0.0, weights=True)
    assert abs(W1 - W1.T).max() < 1e-12 and (W1 - W0).nnz > 0
    off0, off1 = -W0[W0.nonzero()].A1, -W1[W0.nonzero()].A1
    ratio = off1[off0 > 0] / off0[off0 > 0]
    assert ratio.min() > 0.9 and ratio.max() <= 1.0 + 1e-12
    # The sphere's first nonzero eigenvalue (l(l+1) = 2 on the unit sphere) moves by under 5 %.
    from scipy.sparse.linalg import eigsh

    lam = np.sort(eigsh(W1, k=4, M=A, sigma=-1e-3, which="LM")[0])
    assert lam[1:] == pytest.approx(2.0, rel=0.05)


def test_unfiltered_and_guarded_laplacians_are_not_weighted():
    P = fibonacci_sphere(800)
    plain = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=None)[0]
    asked = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=None, weights=True)[0]
    assert abs(plain - asked).max() == 0  # no filter in use: nothing to weight


def test_the_cache_tag_names_the_weights(monkeypatch):
    monkeypatch.setattr(pointcloud, "AGREEMENT_WEIGHTS", True)
    on = pointcloud.point_cloud_laplacian_tag()
    monkeypatch.setattr(pointcloud, "AGREEMENT_WEIGHTS", False)
    assert pointcloud.point_cloud_laplacian_tag() != on
