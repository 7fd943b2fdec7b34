"""Landmarks in every refiner: pinned in every map, steering the region around them, residuals."""

import numpy as np
import pytest
from meshes import bumpy_torus, icosphere, permuted_copy

from corrkit.constraints import (
    LandmarkConstraints,
    landmark_distances,
    landmark_features,
    with_landmark_samples,
)
from corrkit.maps import InitialMap, p2p_to_fmap
from corrkit.registry import registry
from corrkit.shape import Shape

REFINERS = [
    ("nn", {}),
    ("icp", {"iterations": 3}),
    ("zoomout", {"k_max": 24, "k_step": 4}),
    ("zoomout", {"k_max": 24, "k_step": 4, "samples": 300}),
    ("mwp", {"iterations": 3}),
    ("ifm", {"k_max": 24, "k_step": 4, "smooth_steps": 1}),
    ("ifm", {"k_max": 24, "k_step": 4, "samples": 300}),
    ("ifm", {"k_max": 24, "k_step": 4, "smooth_steps": 0, "samples": 300}),
]


@pytest.fixture(scope="module")
def torus_pair():
    V, F = bumpy_torus(36, 16)
    V2, F2, perm = permuted_copy(V, F, seed=4)
    M, N = Shape(V, F), Shape(V2, F2)
    M.eigenbasis(30, use_cache=False)
    N.eigenbasis(30, use_cache=False)
    return M, N, perm


def _refine(name, source, target, init, params):
    spec = registry().get("refiner", name)
    return list(spec.load()(source, target, init, **spec.resolve(params)))


@pytest.mark.parametrize("name,params", REFINERS)
def test_every_refiner_pins_every_landmark_in_every_map(torus_pair, name, params):
    M, N, perm = torus_pair
    rng = np.random.default_rng(1)
    # A poor initial map: the true one heavily perturbed, so the pins have something to correct.
    C = p2p_to_fmap(perm, M.eigenbasis(8)[1], N.eigenbasis(8)[1], N.mass)
    C = C + 0.4 * rng.normal(size=C.shape)
    targets = rng.choice(N.n_vertices, 4, replace=False)
    wrong = (perm[targets] + 97) % M.n_vertices  # deliberately not the true matches: pins must still hold
    landmarks = np.stack([wrong, targets], axis=1)
    states = _refine(name, M, N, InitialMap(C, info={"landmarks": landmarks}), params)
    assert states[-1].final
    for state in states:
        if state.has_dense or state.final:
            np.testing.assert_array_equal(state.p2p[targets], wrong)
        res = state.info["landmark_residuals"]
        assert res.shape == (4,) and np.isfinite(res).all() and (res >= 0).all()


def test_no_landmarks_leaves_the_refiners_unchanged(torus_pair):
    M, N, perm = torus_pair
    C = p2p_to_fmap(perm, M.eigenbasis(8)[1], N.eigenbasis(8)[1], N.mass)
    for name, params in REFINERS:
        plain = _refine(name, M, N, InitialMap(C), params)[-1]
        empty = _refine(name, M, N, InitialMap(C, info={"landmarks": np.zeros((0, 2), int)}),
                        {**params, "landmark_weight": 5.0})[-1]
        np.testing.assert_array_equal(plain.p2p, empty.p2p)
        assert "landmark_residuals" not in plain.info


def test_residuals_measure_how_far_the_map_sends_each_landmark(torus_pair):
    M, N, perm = torus_pair
    C = p2p_to_fmap(perm, M.eigenbasis(20)[1], N.eigenbasis(20)[1], N.mass)
    targets = np.array([5, 200, 400])
    true_sources = perm[targets]
    far = landmark_distances(M, [true_sources[1]])[0].argmax()  # the vertex farthest from the true match
    landmarks = np.stack([np.array([true_sources[0], far, true_sources[2]]), targets], axis=1)
    state = _refine("nn", M, N, InitialMap(C, info={"landmarks": landmarks}), {"landmark_weight": 0.0,
                                                                               "direction": "adjoint"})[-1]
    res = state.info["landmark_residuals"]
    # The exact map sends the correct landmarks home and the wrong one to its true match, as far
    # from the given source vertex as the geodesic distance between the two.
    expected = landmark_distances(M, [far])[0][true_sources[1]] / np.sqrt(M.area)
    assert res[0] < 1e-9 and res[2] < 1e-9
    assert res[1] == pytest.approx(expected, rel=1e-9)
    assert res[1] > 0.3


def _mirror_pair():
    """An ellipsoid with a bump, symmetric under x -> -x only, and a permuted copy."""
    V, F = icosphere(3)
    V = V * np.array([1.0, 0.7, 0.45])
    V[:, 2] += 0.25 * np.exp(-((V[:, 1] - 0.6) ** 2) / 0.05)  # breaks the y and z mirrors
    V2, F2, perm = permuted_copy(V, F, seed=3)
    M, N = Shape(V, F), Shape(V2, F2)
    mirror = np.array([np.argmin(np.linalg.norm(V - v * np.array([-1, 1, 1]), axis=1)) for v in V])
    assert np.allclose(V[mirror] * np.array([-1, 1, 1]), V, atol=1e-9)
    return M, N, perm, mirror


def test_landmarks_steer_their_region_not_only_their_vertex():
    M, N, perm, mirror = _mirror_pair()
    _, pM = M.eigenbasis(30, use_cache=False)
    _, pN = N.eigenbasis(30, use_cache=False)
    flipped = mirror[perm]  # the map onto the mirror image: exactly isometric, globally wrong
    C = p2p_to_fmap(flipped, pM[:, :10], pN[:, :10], N.mass)
    # Three true landmarks on one side (x > 0.3 on the source): the region they are placed in must follow.
    side = np.flatnonzero(M.vertices[:, 0] > 0.5)
    rng = np.random.default_rng(0)
    lm_M = rng.choice(side, 3, replace=False)
    inv = np.argsort(perm)
    landmarks = np.stack([lm_M, inv[lm_M]], axis=1)
    region = inv[side]  # target vertices of that side
    init = InitialMap(C, info={"landmarks": landmarks})
    params = {"k_max": 30, "k_step": 5}
    pinned_only = _refine("zoomout", M, N, init, {**params, "landmark_weight": 0.0})[-1].p2p
    steered = _refine("zoomout", M, N, init, {**params})[-1].p2p
    correct = lambda p2p: np.mean(p2p[region] == perm[region])  # noqa: E731
    assert correct(pinned_only) < 0.2  # three pinned vertices alone leave the flipped region flipped
    assert correct(steered) > 0.8


def test_landmark_features_are_dimensionless_and_saturate():
    V, F = bumpy_torus(30, 14)
    a, b = Shape(V, F), Shape(3.0 * V, F)
    fa = landmark_features(landmark_distances(a, [0, 50]), a.area)
    fb = landmark_features(landmark_distances(b, [0, 50]), b.area)
    np.testing.assert_allclose(fa, fb, rtol=1e-6, atol=1e-9)
    assert fa.shape == (a.n_vertices, 2)
    assert fa[0, 0] == pytest.approx(0.0, abs=1e-6) and fa.max() < 0.3 + 1e-12


def test_landmark_samples_keep_the_first_samples_and_add_missing_landmarks():
    samples, pos = with_landmark_samples(np.array([4, 9, 2]), np.array([9, 7, 1]))
    np.testing.assert_array_equal(samples[:3], [4, 9, 2])
    np.testing.assert_array_equal(samples[pos], [9, 7, 1])
    assert len(samples) == 5


def test_constraints_reject_landmarks_outside_the_meshes(torus_pair):
    M, N, _ = torus_pair
    with pytest.raises(ValueError, match="target"):
        LandmarkConstraints(M, N, np.array([[0, N.n_vertices]]), 1.0)
    with pytest.raises(ValueError, match="at least one"):
        LandmarkConstraints(M, N, np.zeros((0, 2), int), 1.0)
    assert LandmarkConstraints.from_init(M, N, InitialMap(np.eye(3)), 1.0) is None
