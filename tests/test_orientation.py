"""Globally consistent normal signs (corrkit.orientation): visibility votes, dipole consistency."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from meshes import fibonacci_sphere

from corrkit import orientation as ori
from corrkit import pointcloud as pc


def stacked_pancakes(gap: float = 0.3, flat: float = 0.25, n: int = 2500) -> tuple[np.ndarray, np.ndarray]:
    """Two flat ellipsoids (semi-axes 1, 1, ``flat``) one on the other, ``gap`` point spacings
    apart: a large contact, as where two body parts touch. Returns points and true outward normals."""
    S = fibonacci_sphere(n)
    E = S * [1.0, 1.0, flat]
    N = np.c_[S[:, 0], S[:, 1], S[:, 2] / flat]
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    B = E + [0.0, 0.0, 2.0 * flat + gap * pc.mean_spacing(E)]
    return np.vstack([E, B]), np.vstack([N, N])


def pca_normals(P: np.ndarray, seed: int = 0) -> np.ndarray:
    """Unit PCA normals of the 12 nearest with random signs."""
    _, idx = pc.knn(P, 12)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1)
    X = nb - nb.mean(axis=1, keepdims=True)
    N = np.linalg.eigh(np.einsum("nki,nkj->nij", X, X))[1][:, :, 0]
    return N * np.random.default_rng(seed).choice([-1.0, 1.0], len(P))[:, None]


def inward(N: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(np.einsum("nd,nd->n", N, truth) < 0))


def test_random_signs_on_a_sphere_all_end_outward():
    P = fibonacci_sphere(3000)
    N = ori.orient_globally(P, pca_normals(P))
    assert inward(N, P) == 0.0


def test_signed_normals_turns_the_true_directions_with_random_signs_outward():
    """Given directions (here the sphere's exact normals, each with a random sign), ``signed_normals``
    gives back the outward normals: the sign steps of ``estimate_normals`` on any directions."""
    P = fibonacci_sphere(3000)
    flipped = P * np.random.default_rng(1).choice([-1.0, 1.0], len(P))[:, None]
    _, idx = pc.knn(P, 12)
    N = ori.signed_normals(P, flipped, idx, 12)
    assert np.allclose(np.abs(N), np.abs(P)) and inward(N, P) == 0.0


def test_visible_points_face_the_camera():
    """Hidden point removal on a sphere: a far camera sees (about) its hemisphere and nothing behind."""
    P = fibonacci_sphere(2000)
    seen = ori.visible_from(P, np.array([0.0, 0.0, 10.0]), 1000.0)
    assert len(seen) > 0.3 * len(P)
    assert (P[seen, 2] > 0.05).all()


def test_stacked_parts_get_outward_normals_where_the_outside_vote_leaves_some_inward(monkeypatch):
    """Two flat ellipsoids 0.3 spacings apart: the outside vote leaves 1.6 % of the points inward
    (measured), mostly at the contact; the global orientation leaves 0.4 % or fewer."""
    P, truth = stacked_pancakes()
    monkeypatch.setattr(pc, "NORMAL_ORIENTATION", "outside")
    before = inward(pc.estimate_normals(P), truth)
    monkeypatch.setattr(pc, "NORMAL_ORIENTATION", "global")
    after = inward(pc.estimate_normals(P), truth)
    assert before > 0.01
    assert after <= 0.005 and after < 0.5 * before


def test_a_torus_with_a_nearly_closed_hole_gets_outward_normals():
    """A torus (R = 1, r = 0.9): across its hole, the tube's inner sides are 0.2 apart (about 1.5
    point spacings) and face each other."""
    rng = np.random.default_rng(1)
    R, r, n = 1.0, 0.9, 6000
    u, v = rng.uniform(0, 2 * np.pi, (2, 4 * n))
    keep = rng.uniform(0, R + r, 4 * n) < R + r * np.cos(v)  # uniform in area
    u, v = u[keep][:n], v[keep][:n]
    centre = np.stack([R * np.cos(u), R * np.sin(u), 0 * u], axis=1)
    out = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], axis=1)
    P = centre + r * out
    N = ori.orient_globally(P, pca_normals(P, seed=2))
    assert inward(N, out) < 0.002


def test_orientation_does_not_depend_on_the_order_of_the_points():
    P, _ = stacked_pancakes(n=1500)
    N0 = pca_normals(P, seed=3)
    perm = np.random.default_rng(4).permutation(len(P))
    N = ori.orient_globally(P, N0)
    Np = ori.orient_globally(P[perm], N0[perm])
    np.testing.assert_array_equal(np.sign(np.einsum("nd,nd->n", Np, N[perm])), 1.0)


def test_sign_descent_ends_in_a_local_minimum_and_never_raises_the_energy():
    rng = np.random.default_rng(5)
    n = 300
    M = sp.random(n, n, density=0.05, random_state=6, data_rvs=lambda k: rng.normal(size=k))
    M = sp.csr_matrix(M + M.T)
    M.setdiag(0.0)
    M.eliminate_zeros()
    s0 = rng.choice([-1.0, 1.0], n)
    s = ori.descend_signs(M, s0)
    assert s @ (M @ s) <= s0 @ (M @ s0)
    assert (s * (M @ s) <= 1e-12).all()  # no single flip lowers s^T M s


@pytest.mark.parametrize("mode", ["outside", "global"])
def test_an_open_sheet_keeps_one_orientation_in_both_modes(monkeypatch, mode):
    """No closed surface, no outside: the global step is not applied and the tree's signs stay."""
    monkeypatch.setattr(pc, "NORMAL_ORIENTATION", mode)
    x, y = np.meshgrid(np.linspace(0, 1, 40), np.linspace(0, 1, 40))
    P = np.c_[x.ravel(), y.ravel(), 0.1 * np.sin(3 * x.ravel())]
    dots = pc.estimate_normals(P)[:, 2]
    assert (dots > 0.5).all() or (dots < -0.5).all()


def test_the_default_laplacian_of_estimated_normals_parts_stacked_shapes(monkeypatch):
    """With the globally oriented normals, the agreement filter (the default for estimated normals)
    cuts the stiffness between two stacked parts to under 0.3 x that of the tilt filter alone
    (measured 64 against 280); with the outside vote's signs it stays at 0.84 x (235), because the
    flipped points at the contact agree with the part they face."""
    P, _ = stacked_pancakes()
    half = len(P) // 2
    N = pc.estimate_normals(P)
    assert pc.ESTIMATED_NORMAL_AGREEMENT == 0.0
    W_tilt, _ = pc.surface_point_cloud_laplacian(P, N)
    W, A = pc.shape_point_cloud_laplacian(P, N)
    across = abs(W[:half, half:]).sum()
    assert across < 0.3 * abs(W_tilt[:half, half:]).sum()
    assert abs(A.diagonal()[:half].sum() - A.diagonal()[half:].sum()) < 0.02 * A.diagonal().sum()
    monkeypatch.setattr(pc, "NORMAL_ORIENTATION", "outside")
    W_out, _ = pc.shape_point_cloud_laplacian(P, pc.estimate_normals(P))
    assert abs(W_out[:half, half:]).sum() > 2.0 * across
