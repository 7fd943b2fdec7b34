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


def _sphere_error(n: int, weights: bool) -> float:
    """Largest relative error of the first 8 nonzero eigenvalues of the unit sphere's cloud Laplacian
    against the closed form l (l + 1): 2 (three times), 6 (five times)."""
    from scipy.sparse.linalg import eigsh

    P = fibonacci_sphere(n)
    W, A = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=0.0, weights=weights)
    lam = np.sort(eigsh(W, k=9, M=A, sigma=-1e-3, which="LM")[0])[1:]
    return float(np.abs(lam / np.repeat([2.0, 6.0], [3, 5]) - 1).max())


def test_the_weighted_sphere_spectrum_converges_to_the_closed_form_like_the_unweighted_one():
    # On a chord of angle a the factor is cos(a) cos(a/2)^2 = 1 - O(a^2): a bias of the order of the
    # discretisation's own (measured: unweighted 0.50 % and 0.12 %, weighted 1.19 % and 0.29 % at
    # 1500 and 6000 points), so the weighted Laplacian converges at the same rate.
    coarse, fine = _sphere_error(1500, True), _sphere_error(6000, True)
    assert _sphere_error(1500, False) < 0.006 and coarse < 0.015
    assert fine < 0.35 * coarse  # second order: 4 x the points, about a quarter of the error


def test_a_smooth_sphere_keeps_nearly_its_weights():
    P = fibonacci_sphere(1500)
    W0, _ = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=0.0)
    W1, _ = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=0.0, weights=True)
    assert abs(W1 - W1.T).max() < 1e-12 and (W1 - W0).nnz > 0
    off0, off1 = -W0[W0.nonzero()].A1, -W1[W0.nonzero()].A1
    ratio = off1[off0 > 0] / off0[off0 > 0]
    assert ratio.min() > 0.9 and ratio.max() <= 1.0 + 1e-12


def test_a_flat_sheet_is_unchanged_and_keeps_the_squares_spectrum():
    # Equal normals and in-plane edges: every factor is exactly 1. The unit square's Neumann
    # eigenvalues are pi^2 (m^2 + n^2): 1, 1, 2, 4, 4 times pi^2.
    from scipy.sparse.linalg import eigsh

    P = _jittered_sheet(31)
    N = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    W0, A = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0)
    W1, _ = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0, weights=True)
    assert abs(W1 - W0).max() == 0
    lam = np.sort(eigsh(W1, k=6, M=A, sigma=-1e-3, which="LM")[0])[1:] / np.pi ** 2
    assert lam == pytest.approx([1, 1, 2, 4, 4], rel=0.05)


def test_weights_lie_in_the_unit_interval_and_keep_a_laplacian_on_a_noisy_cloud():
    from scipy.sparse.linalg import eigsh

    rng = np.random.default_rng(1)
    P = fibonacci_sphere(1500) * (1 + 0.01 * rng.standard_normal((1500, 1)))
    N = P / np.linalg.norm(P, axis=1, keepdims=True) + 0.2 * rng.standard_normal(P.shape)  # rough normals
    W0, A = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0)
    W1, _ = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0, weights=True)
    r, c = W0.nonzero()
    off = r != c
    ratio = W1[r[off], c[off]].A1 / W0[r[off], c[off]].A1
    assert ratio.min() >= 0.0 and ratio.max() <= 1.0 and ratio.min() < 0.5  # some edges do lose
    assert abs(W1 - W1.T).max() == 0  # the factor is symmetric in (i, j) to the bit
    assert abs(np.asarray(W1.sum(axis=1))).max() < 1e-12 * abs(W1.diagonal()).max()
    lam = np.sort(eigsh(W1, k=3, M=A, sigma=-1e-3, which="LM")[0])
    assert abs(lam[0]) < 1e-9 and lam[1] > 0.5  # positive semi-definite, still one piece


def _jittered_sheet(m: int, seed: int = 0) -> np.ndarray:
    """An ``m x m`` grid of the unit square in z = 0, jittered by 0.01 (unique local Delaunay)."""
    u = np.linspace(0.0, 1.0, m)
    X, Y = np.meshgrid(u, u)
    P = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    P[:, :2] = np.clip(P[:, :2] + np.random.default_rng(seed).uniform(-0.01, 0.01, (len(P), 2)), 0, 1)
    return P


def test_two_touching_sheets_are_coupled_less():
    # Two sheets 0.02 apart (spacing 0.05) whose normals agree: the tilt and agreement filters keep
    # the edges between them; the weights leave the edges within a sheet as they are and weaken each
    # edge between them to 1 - (gap / length)^2.
    sheet = _jittered_sheet(21)
    P = np.vstack([sheet, sheet + [0.025, 0.025, 0.02]])
    N = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    h = len(sheet)
    W0, _ = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0)
    W1, _ = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=0.0, weights=True)
    within0, within1 = W0[:h, :h] - sp.diags(W0.diagonal()[:h]), W1[:h, :h] - sp.diags(W1.diagonal()[:h])
    assert abs(within1 - within0).max() == 0
    across0, across1 = sp.coo_matrix(W0[:h, h:]), W1[:h, h:]
    assert across0.nnz > 0
    length = np.linalg.norm(P[h + across0.col] - P[across0.row], axis=1)
    assert across1[across0.row, across0.col].A1 == pytest.approx(across0.data * (1 - (0.02 / length) ** 2))
    # The antisymmetric indicator's Rayleigh quotient (+1 on one sheet, -1 on the other) measures the coupling.
    x = np.r_[np.ones(h), -np.ones(h)]
    assert x @ (W1 @ x) < 0.8 * (x @ (W0 @ x))


def test_given_normals_are_not_weighted(monkeypatch):
    monkeypatch.setattr(pointcloud, "AGREEMENT_WEIGHTS", True)
    P = fibonacci_sphere(800)
    N = P + 0.1 * np.random.default_rng(2).standard_normal(P.shape)
    given = pointcloud.shape_point_cloud_laplacian(P, N, given_normals=True)[0]
    plain = pointcloud.surface_point_cloud_laplacian(P, N, min_dot=pointcloud.GIVEN_NORMAL_AGREEMENT)[0]
    assert abs(given - plain).max() == 0
    estimated = pointcloud.shape_point_cloud_laplacian(P, N)[0]
    assert abs(estimated - plain).max() > 0  # the same normals, estimated: weighted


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


def test_a_clouds_eigenbasis_cache_key_names_the_weights_and_a_given_normals_key_does_not(monkeypatch):
    from corrkit.shape import Shape

    P = fibonacci_sphere(300)
    keys = {}
    for on in (True, False):
        monkeypatch.setattr(pointcloud, "AGREEMENT_WEIGHTS", on)
        keys[on] = (Shape(P, None, "cloud").content_key, Shape(P, None, "given", normals=P.copy()).content_key)
    assert keys[True][0] != keys[False][0] and keys[True][1] == keys[False][1]


def test_distances_are_measured_without_the_weights_and_the_matching_keeps_them(monkeypatch):
    """The weights lengthen a body cloud's heat geodesics (relative error against the mesh's 0.03-0.17
    -> 0.14-0.50 on 15 training shapes, docs/studies/pc13.md): errors and the app's distances are
    measured on the unweighted Laplacian, the matching's landmark geodesics keep the weighted one."""
    from corrkit.geodesics import geodesic_solver
    from corrkit.shape import Shape

    P = fibonacci_sphere(2000)
    cloud = Shape(P, None, "cloud")
    W_match, A = cloud.laplacian
    W_measure, A_measure = cloud.measure_laplacian
    assert abs(W_match - W_measure).max() > 1e-3 and A_measure is A  # the weights apply on this cloud
    monkeypatch.setattr(pointcloud, "AGREEMENT_WEIGHTS", False)
    assert abs(Shape(P, None, "unweighted").laplacian[0] - W_measure).max() == 0
    sources = [0, 700, 1400]
    true = np.arccos(np.clip(P[sources] @ P.T, -1.0, 1.0))  # the unit sphere's great-circle distances
    measured = geodesic_solver(cloud).distances(sources)
    matching = geodesic_solver(cloud, for_matching=True).distances(sources)
    reference = pointcloud.PointCloudGeodesics(P, cloud.normals, W_measure, A).distances(sources)
    assert np.array_equal(measured, reference) and not np.allclose(measured, matching)
    far = true > 0.3
    assert np.median(np.abs(measured[far] / true[far] - 1)) < 0.06


def test_a_meshs_measuring_laplacian_is_its_laplacian():
    from meshes import icosphere

    from corrkit.shape import Shape

    V, F = icosphere(2)
    mesh = Shape(V, F, "mesh")
    assert mesh.measure_laplacian is mesh.laplacian
