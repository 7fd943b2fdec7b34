"""Nearest neighbours and the baseline refiners on exact isometries."""

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy

from corrkit.maps import InitialMap, knn_search, nearest_neighbors, p2p_to_fmap
from corrkit.refine import icp_refiner, nn_refiner, zoomout_refiner
from corrkit.shape import Shape


def test_nearest_neighbors_match_brute_force_in_high_dimension():
    rng = np.random.default_rng(0)
    q, d = rng.normal(size=(300, 60)), rng.normal(size=(500, 60))
    brute = ((q[:, None, :] - d[None]) ** 2).sum(-1)
    np.testing.assert_array_equal(nearest_neighbors(q, d, chunk=37), brute.argmin(1))
    idx, dist = knn_search(q, d, 5, chunk=41)
    np.testing.assert_array_equal(idx, np.argsort(brute, axis=1)[:, :5])
    np.testing.assert_allclose(dist, np.sort(brute, axis=1)[:, :5], rtol=1e-9)


@pytest.fixture(scope="module")
def isometric_pair():
    V, F = bumpy_torus(40, 18)
    V2, F2, perm = permuted_copy(V, F, seed=2)
    M, N = Shape(V, F), Shape(V2, F2)
    _, pM = M.eigenbasis(40, use_cache=False)
    _, pN = N.eigenbasis(40, use_cache=False)
    C_true = p2p_to_fmap(perm, pM[:, :8], pN[:, :8], N.mass)
    return M, N, perm, C_true


def _noisy(C, scale, seed=0):
    return C + scale * np.random.default_rng(seed).normal(size=C.shape)


def test_zoomout_recovers_the_permutation_from_a_noisy_small_map(isometric_pair):
    M, N, perm, C = isometric_pair
    states = list(zoomout_refiner(M, N, InitialMap(_noisy(C, 0.05)), k_max=40, k_step=4))
    assert [s.step for s in states] == list(range(len(states)))
    assert states[0].k == 8 and states[-1].k == 40 and states[-1].final
    assert all(not s.final for s in states[:-1])
    assert np.mean(states[-1].p2p == perm) > 0.99
    assert states[-1].C.shape == (40, 40)


def test_sampled_zoomout_recovers_dense_map(isometric_pair):
    M, N, perm, C = isometric_pair
    last = list(zoomout_refiner(M, N, InitialMap(C), k_max=30, k_step=5, samples=300))[-1]
    assert last.p2p.shape == (N.n_vertices,)
    # samples on the two shapes do not coincide, so the map is exact only up to about an edge
    off = np.linalg.norm(M.vertices[last.p2p] - M.vertices[perm], axis=1)
    assert np.mean(off < 1.5 * M.mean_edge_length) > 0.95


def test_icp_and_nn(isometric_pair):
    M, N, perm, C = isometric_pair
    icp = list(icp_refiner(M, N, InitialMap(_noisy(C, 0.05)), iterations=5))
    assert icp[-1].final and len(icp) <= 6
    assert np.mean(icp[-1].p2p == perm) > 0.95
    for direction in ("pushforward", "adjoint"):
        (state,) = list(nn_refiner(M, N, InitialMap(C), direction=direction))
        assert state.final and np.mean(state.p2p == perm) > 0.9


def test_refiners_are_deterministic(isometric_pair):
    M, N, _, C = isometric_pair
    a = list(zoomout_refiner(M, N, InitialMap(C), k_max=20, k_step=4, samples=200, seed=3))[-1].p2p
    b = list(zoomout_refiner(M, N, InitialMap(C), k_max=20, k_step=4, samples=200, seed=3))[-1].p2p
    np.testing.assert_array_equal(a, b)


def test_the_baseline_refiners_share_one_start(isometric_pair):
    # nn (adjoint), ICP and ZoomOut start from the same step: the initial C at its own size and the
    # pointwise map of it, with the landmarks pinned, whatever basis ZoomOut grows into.
    M, N, perm, C = isometric_pair
    init = InitialMap(_noisy(C, 0.1), info={"landmarks": np.array([[perm[5], 5], [perm[300], 300]])})
    first = [next(iter(run)) for run in (nn_refiner(M, N, init, direction="adjoint"), icp_refiner(M, N, init),
                                         zoomout_refiner(M, N, init, k_max=24, k_step=4, partial="off"))]
    for state in first:
        assert state.step == 0 and state.C.shape == (8, 8)
        np.testing.assert_array_equal(state.C, first[0].C)
        np.testing.assert_array_equal(state.p2p, first[0].p2p)
        assert state.p2p[5] == perm[5] and state.p2p[300] == perm[300]
