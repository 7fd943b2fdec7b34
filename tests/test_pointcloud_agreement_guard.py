"""The normal-agreement filter on estimated normals is dropped when it would cut the surface apart
(``corrkit.pointcloud.MAX_AGREEMENT_CUT``), as on noisy clouds whose signs flip in patches."""

from __future__ import annotations

import numpy as np
from meshes import fibonacci_sphere
from scipy.sparse.csgraph import connected_components

from corrkit import pointcloud


def _pieces(W) -> int:
    return connected_components(W != 0, directed=False)[0]


def _flipped_patches(P: np.ndarray, count: int, size: int, seed: int = 0) -> np.ndarray:
    """Outward normals of the sphere with ``count`` patches of ``size`` nearest points turned inward."""
    from scipy.spatial import cKDTree

    normals = P.copy()
    rng = np.random.default_rng(seed)
    for c in rng.choice(len(P), count, replace=False):
        normals[cKDTree(P).query(P[c], size)[1]] *= -1
    return normals


def test_oriented_normals_keep_the_filter_and_one_piece():
    P = fibonacci_sphere(1500)
    W, _ = pointcloud.shape_point_cloud_laplacian(P, P.copy())
    Wf, _ = pointcloud.surface_point_cloud_laplacian(P, P.copy(), min_dot=pointcloud.ESTIMATED_NORMAL_AGREEMENT,
                                                     weights=pointcloud.AGREEMENT_WEIGHTS)
    assert _pieces(W) == 1 and abs(W - Wf).max() == 0


def test_patches_of_flipped_signs_drop_the_filter_instead_of_cutting_them_off():
    P = fibonacci_sphere(1500)
    normals = _flipped_patches(P, count=6, size=15)
    Wf, _ = pointcloud.surface_point_cloud_laplacian(P, normals, min_dot=pointcloud.ESTIMATED_NORMAL_AGREEMENT)
    Wp, _ = pointcloud.surface_point_cloud_laplacian(P, normals, min_dot=None)
    share = pointcloud.agreement_cut_share(Wf, Wp)
    assert _pieces(Wf) > 1 and share > pointcloud.MAX_AGREEMENT_CUT  # the filter alone would cut them off
    W, _ = pointcloud.shape_point_cloud_laplacian(P, normals)
    assert _pieces(W) == 1 and abs(W - Wp).max() == 0


def test_a_single_stray_point_cut_off_does_not_drop_the_filter():
    P = fibonacci_sphere(1500)
    normals = _flipped_patches(P, count=1, size=1, seed=3)
    Wf, _ = pointcloud.surface_point_cloud_laplacian(P, normals, min_dot=pointcloud.ESTIMATED_NORMAL_AGREEMENT)
    Wp, _ = pointcloud.surface_point_cloud_laplacian(P, normals, min_dot=None)
    assert pointcloud.agreement_cut_share(Wf, Wp) <= pointcloud.MAX_AGREEMENT_CUT
    W, _ = pointcloud.shape_point_cloud_laplacian(P, normals)
    if pointcloud.AGREEMENT_WEIGHTS:  # the filter is kept, so its Laplacian is weighted
        Wf = pointcloud.agreement_weighted(Wf, P, normals)
    assert abs(W - Wf).max() == 0


def test_a_dropped_filter_measures_on_the_laplacian_it_matches_with():
    P = fibonacci_sphere(1500)
    normals = _flipped_patches(P, count=6, size=15)
    W, A, W_measure = pointcloud.shape_point_cloud_laplacians(P, normals)
    assert W_measure is W and abs(W - pointcloud.shape_point_cloud_laplacian(P, normals)[0]).max() == 0
