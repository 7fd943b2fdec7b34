"""WKS/HKS against invariants that follow from A-orthonormality."""

import numpy as np
from meshes import bumpy_torus, permuted_copy

from corrkit.descriptors import hks, landmark_hks, landmark_wks, normalize_columns, wks
from corrkit.shape import Shape


def _basis():
    V, F = bumpy_torus(30, 15)
    s = Shape(V, F)
    return s, *s.eigenbasis(40, use_cache=False)


def test_each_wks_and_hks_column_integrates_to_one():
    # sum_x a_x phi_i(x)^2 = 1 and the filter weights sum to one, so every column integrates to 1
    s, evals, evecs = _basis()
    for desc in (wks(evals, evecs, 30), hks(evals, evecs, 30)):
        np.testing.assert_allclose(s.mass @ desc, 1.0, rtol=1e-10)


def test_landmark_kernels_integrate_to_zero():
    # sum_x a_x phi_i(x) = 0 for i > 1 and the constant eigenfunction is skipped by WKS
    s, evals, evecs = _basis()
    np.testing.assert_allclose(s.mass @ landmark_wks(evals, evecs, [3, 50], 8), 0.0, atol=1e-10)


def test_landmark_kernel_is_symmetric_in_its_two_points():
    s, evals, evecs = _basis()
    a, b = 7, 222
    ka = landmark_hks(evals, evecs, [a], 5)
    kb = landmark_hks(evals, evecs, [b], 5)
    np.testing.assert_allclose(ka[b], kb[a], rtol=1e-10)


def test_descriptors_follow_a_vertex_permutation():
    V, F = bumpy_torus(30, 15)
    V2, F2, perm = permuted_copy(V, F)
    e1, p1 = Shape(V, F).eigenbasis(30, use_cache=False)
    e2, p2 = Shape(V2, F2).eigenbasis(30, use_cache=False)
    np.testing.assert_allclose(wks(e1, p1, 20)[perm], wks(e2, p2, 20), atol=1e-8)


def test_normalize_columns_gives_unit_area_norm():
    s, evals, evecs = _basis()
    d = normalize_columns(wks(evals, evecs, 10), s.mass)
    np.testing.assert_allclose(np.sqrt(s.mass @ d**2), 1.0)
