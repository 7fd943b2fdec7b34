"""Confidence without ground truth and suggested landmarks, checked against facts known in advance."""

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy

from corrkit.confidence import (
    FEATURES,
    MODEL,
    ConfidenceModel,
    commute_embedding,
    commute_signal,
    confidence_features,
    distortion_signal,
    fold_signal,
    hires_signal,
    map_confidence,
    model_inputs,
    residual_signal,
    stretch_signal,
)
from corrkit.constraints import landmark_distances
from corrkit.maps import p2p_to_fmap
from corrkit.shape import Shape
from corrkit.suggest import suggest_landmarks, unreliable_mass

N_MAJOR, N_MINOR = 40, 18


def _pair(scale_M=1.0, scale_N=1.0):
    V, F = bumpy_torus(N_MAJOR, N_MINOR)
    V2, F2, perm = permuted_copy(V, F, seed=5)
    M, N = Shape(scale_M * V, F), Shape(scale_N * V2, F2)
    for s in (M, N):
        s.eigenbasis(40, use_cache=False)
    return M, N, perm


@pytest.fixture(scope="module")
def pair():
    return _pair()


def _planted(M, N, perm, centre=100, radius=0.25):
    """The exact map, except a geodesic disc of the source: its target vertices are sent half way round the torus.

    Locally the wrong region is still an almost rigid copy (a shift along the torus), so only the
    global distortion shows it. Returns ``(p2p, target vertices of the disc)``.
    """
    d = landmark_distances(M, [centre])[0] / np.sqrt(M.area)
    disc = np.flatnonzero(d < radius)
    a, b = np.divmod(np.arange(M.n_vertices), N_MINOR)
    shifted = ((a + N_MAJOR // 2) % N_MAJOR) * N_MINOR + b
    p2p = perm.copy()
    inv = np.argsort(perm)
    wrong_targets = inv[disc]
    p2p[wrong_targets] = shifted[perm[wrong_targets]]
    return p2p, wrong_targets


def test_an_exact_isometry_is_reliable_everywhere(pair):
    M, N, perm = pair
    C = p2p_to_fmap(perm, M.eigenbasis(30)[1], N.eigenbasis(30)[1], N.mass)
    feats = confidence_features(M, N, perm, C)
    assert set(feats) == set(FEATURES)
    assert np.abs(feats["distortion"]).max() < 1e-9  # same mesh: geodesics are preserved exactly
    assert np.abs(feats["stretch"]).max() < 1e-9  # every edge keeps its length
    assert np.abs(feats["residual"]).max() < 1e-6  # the exact C predicts every match
    assert np.abs(feats["cycle"]).max() < 1e-9  # the backward map of the exact C inverts it
    assert np.abs(feats["commute"]).max() < 1e-5  # the same spectrum: commute-time distances are kept
    assert feats["fold"].max() == 0.0  # every face keeps its orientation
    assert feats["hires"].max() < 1e-6  # pulled-back eigenfunctions are target ones: nothing beyond the basis
    conf = map_confidence(M, N, perm, C)
    assert conf.min() > 0.9


def test_a_planted_wrong_region_gets_low_confidence_there(pair):
    M, N, perm = pair
    p2p, wrong = _planted(M, N, perm)
    conf = map_confidence(M, N, p2p)
    rest = np.setdiff1d(np.arange(N.n_vertices), wrong)
    # far from the wrong region (its smoothed signal fades with distance)
    dist = landmark_distances(N, wrong[:1])[0] / np.sqrt(N.area)
    far = rest[dist[rest] > 0.45]
    assert conf[wrong].mean() < 0.5
    assert conf[far].mean() > 0.8
    assert conf[wrong].mean() < conf[far].mean() - 0.4


def test_the_distortion_signal_finds_a_locally_rigid_but_misplaced_region(pair):
    M, N, perm = pair
    p2p, wrong = _planted(M, N, perm)
    sig = distortion_signal(M, N, p2p, np.arange(0, N.n_vertices, 23))
    rest = np.setdiff1d(np.arange(N.n_vertices), wrong)
    assert np.median(sig[wrong]) > 5 * np.median(sig[rest])
    # the wrong region holds misplaced anchors too: trusting them would flag the right part as well
    untrusted = distortion_signal(M, N, p2p, np.arange(0, N.n_vertices, 23), trust=None)
    assert np.median(untrusted[rest]) > 10 * np.median(sig[rest]) + 0.1
    assert np.median(stretch_signal(M, N, p2p)[wrong]) < 0.15  # locally it is nearly an isometry (8 % stretch)


def test_the_commute_signal_finds_the_misplaced_region_and_trusts_only_right_anchors(pair):
    M, N, perm = pair
    p2p, wrong = _planted(M, N, perm)
    anchors = np.arange(0, N.n_vertices, 23)
    rest = np.setdiff1d(np.arange(N.n_vertices), wrong)
    sig = commute_signal(M, N, p2p, anchors)
    assert np.median(sig[wrong]) > 0.3  # a region half way round the torus: its coarse distances all change
    assert np.median(sig[rest]) < 1e-6  # the right part, measured against the trusted (right) anchors only
    untrusted = commute_signal(M, N, p2p, anchors, trust=None)
    assert np.median(untrusted[rest]) > 0.1  # the misplaced anchors would flag the right part too
    # scale-invariant, even with different scales on the two shapes
    M2, N2, _ = _pair(scale_M=0.2, scale_N=3.0)
    np.testing.assert_allclose(commute_signal(M2, N2, p2p, anchors), sig, atol=1e-6)


def _reflected(perm):
    """The exact map composed with the torus's reflection v -> -v (z -> -z): orientation-reversing everywhere."""
    a, b = np.divmod(np.arange(N_MAJOR * N_MINOR), N_MINOR)
    return (a * N_MINOR + (-b) % N_MINOR)[perm]


def test_the_fold_signal_finds_a_mirrored_map_whatever_the_windings(pair):
    M, N, perm = pair
    mirrored = _reflected(perm)
    assert fold_signal(M, N, perm).max() == 0.0
    assert fold_signal(M, N, mirrored).min() > 0.99  # every image triangle is flipped
    # the target wound the other way round (inward normals): the same meshes, the same answer
    N_in = Shape(N.vertices, N.faces[:, ::-1])
    assert fold_signal(M, N_in, perm).max() == 0.0
    assert fold_signal(M, N_in, mirrored).min() > 0.99
    # a point cloud's one-ring triangles (target) and its own normals (source) see it too (conf14;
    # before, the signal was 0 on any cloud)
    cloud = Shape(N.vertices, np.zeros((0, 3), dtype=np.int64))
    assert fold_signal(M, cloud, mirrored).mean() > 0.9 and fold_signal(M, cloud, perm).mean() < 0.05
    assert fold_signal(Shape(M.vertices, np.zeros((0, 3), dtype=np.int64)), N, mirrored).mean() > 0.9
    # a map that is an exact isometry but mirrored still scores below the exact map (the other
    # signals see nothing, and the model adds up log-signals, so it cannot go low)
    assert map_confidence(M, N, mirrored).mean() < map_confidence(M, N, perm).mean() - 0.03
    M2, N2, _ = _pair(scale_M=0.2, scale_N=3.0)
    np.testing.assert_allclose(fold_signal(M2, N2, mirrored), fold_signal(M, N, mirrored), atol=1e-12)


def test_a_planted_mirrored_region_gets_low_confidence_through_the_fold_signal(pair):
    M, N, perm = pair
    inv = np.argsort(perm)
    centre = 20 * N_MINOR  # on the reflection's fixed circle v = 0: the disc is mirrored onto itself
    disc = np.flatnonzero(landmark_distances(M, [centre])[0] / np.sqrt(M.area) < 0.25)
    p2p, wrong = perm.copy(), inv[disc]
    p2p[wrong] = _reflected(perm)[wrong]
    far = landmark_distances(N, [inv[centre]])[0] / np.sqrt(N.area) > 0.45
    fold = fold_signal(M, N, p2p)
    assert fold[wrong].mean() > 0.9 and fold[far].max() == 0.0
    conf = map_confidence(M, N, p2p)
    assert conf[wrong].mean() < 0.4 and conf[far].mean() > 0.9
    # the same map with its fold signal taken away: the other signals alone leave the disc far more reliable
    inputs = model_inputs(N, confidence_features(M, N, p2p, which=tuple(MODEL.coefficients)))
    inputs["fold"][:] = 0.0
    assert MODEL(inputs)[wrong].mean() > conf[wrong].mean() + 0.3


def test_the_commute_embedding_gives_the_effective_resistance_with_the_full_spectrum():
    # sum_i (phi_i(x) - phi_i(y))^2 / lambda_i over all eigenpairs = (e_x - e_y)^T W^+ (e_x - e_y):
    # the effective resistance between x and y in the cotangent network, whatever the mass
    V, F = bumpy_torus(8, 6)
    S = Shape(V, F)
    E = commute_embedding(S, S.n_vertices)
    assert E.shape == (S.n_vertices, S.n_vertices - 1)  # the constant eigenfunction is left out
    G = np.linalg.pinv(S.laplacian[0].toarray())
    x, y = np.array([0, 3, 17, 22]), np.array([40, 5, 29, 23])
    resistance = G[x, x] + G[y, y] - 2 * G[x, y]
    np.testing.assert_allclose(np.linalg.norm(E[x] - E[y], axis=1) ** 2, resistance, rtol=1e-6)


def test_the_residual_signal_finds_matches_their_functional_map_does_not_explain(pair):
    M, N, perm = pair
    p2p, wrong = _planted(M, N, perm)
    rest = np.setdiff1d(np.arange(N.n_vertices), wrong)
    # the functional map of the exact correspondence: the planted matches are half way round the
    # torus from where it puts them, the others exactly where it puts them
    C_true = p2p_to_fmap(perm, M.eigenbasis(30)[1], N.eigenbasis(30)[1], N.mass)
    res = residual_signal(M, N, p2p, C_true)
    assert np.abs(res[rest]).max() < 1e-6
    assert res[wrong].min() > 0.05
    # the functional map fitted to the planted map itself: 30 eigenfunctions cannot follow the jump
    # in and out of the disc, so the residual still singles out the wrong region
    C_fit = p2p_to_fmap(p2p, M.eigenbasis(30)[1], N.eigenbasis(30)[1], N.mass)
    res_fit = residual_signal(M, N, p2p, C_fit)
    assert np.median(res_fit[wrong]) > 2 * np.median(res_fit[rest])
    # scale-invariant: the unit-area eigenbases do not change when either mesh is scaled
    M2, N2, _ = _pair(scale_M=0.2, scale_N=3.0)
    np.testing.assert_allclose(residual_signal(M2, N2, p2p, C_fit), res_fit, atol=1e-6)


def test_the_hires_signal_finds_a_planted_local_scramble(pair):
    M, N, perm = pair
    inv = np.argsort(perm)
    centre = 7 * N_MINOR + 9
    disc = np.flatnonzero(landmark_distances(M, [centre])[0] / np.sqrt(M.area) < 0.12)
    wrong = inv[disc]
    p2p = perm.copy()
    p2p[wrong] = perm[np.random.default_rng(1).permutation(wrong)]  # the disc's matches shuffled among themselves
    assert (p2p[wrong] != perm[wrong]).mean() > 0.8
    sig = hires_signal(M, N, p2p)
    far = landmark_distances(N, [inv[centre]])[0] / np.sqrt(N.area) > 0.4
    # the pulled-back functions jump inside the disc: high frequencies there, almost none far away
    assert np.median(sig[wrong]) > 20 * np.median(sig[far])
    assert np.median(sig[far]) < 0.05  # the projection rings a little beyond the disc
    conf = map_confidence(M, N, p2p)
    # the scrambled disc is ranked lowest: its vertices make up the least confident part of the shape
    lowest = np.argsort(conf)[: len(wrong)]
    assert np.isin(lowest, wrong).mean() > 0.7
    assert conf[wrong].mean() < conf[far].mean() - 0.3
    # scale-invariant, with different scales on the two shapes
    M2, N2, _ = _pair(scale_M=0.2, scale_N=3.0)
    np.testing.assert_allclose(hires_signal(M2, N2, p2p), sig, atol=1e-6)


def test_confidence_is_in_the_unit_interval_for_any_map(pair):
    M, N, _ = pair
    p2p = np.random.default_rng(0).integers(0, M.n_vertices, N.n_vertices)
    conf = map_confidence(M, N, p2p)
    assert conf.shape == (N.n_vertices,)
    assert np.isfinite(conf).all() and conf.min() >= 0.0 and conf.max() <= 1.0
    assert conf.mean() < 0.5  # a random map is unreliable


def test_confidence_is_invariant_to_scaling_the_meshes(pair):
    M, N, perm = pair
    p2p, _ = _planted(M, N, perm)
    conf = map_confidence(M, N, p2p)
    M2, N2, _ = _pair(scale_M=7.0, scale_N=7.0)
    np.testing.assert_allclose(map_confidence(M2, N2, p2p), conf, atol=1e-6)
    # the geometric signals do not even need the same scale on both shapes
    M3, N3, _ = _pair(scale_M=0.2, scale_N=3.0)
    anchors = np.arange(0, N.n_vertices, 31)
    np.testing.assert_allclose(distortion_signal(M3, N3, p2p, anchors), distortion_signal(M, N, p2p, anchors),
                               atol=1e-7)
    np.testing.assert_allclose(stretch_signal(M3, N3, p2p), stretch_signal(M, N, p2p), atol=1e-9)


def test_landmark_vertices_are_reliable_and_bad_maps_are_refused(pair):
    M, N, perm = pair
    p2p, wrong = _planted(M, N, perm)
    landmarks = np.array([[p2p[wrong[0]], wrong[0]]])
    assert map_confidence(M, N, p2p, landmarks=landmarks)[wrong[0]] == 1.0
    with pytest.raises(ValueError, match="one entry per target vertex"):
        map_confidence(M, N, p2p[:-1])
    with pytest.raises(ValueError, match="do not exist"):
        map_confidence(M, N, np.full(N.n_vertices, M.n_vertices))


def test_the_model_is_a_logistic_combination():
    model = ConfidenceModel(2.0, {"a": -1.0, "b": 0.0})
    out = model({"a": np.array([0.0, 1.0, 100.0]), "b": np.array([5.0, 5.0, 5.0])})
    assert np.all(np.diff(out) < 0) and out.min() > 0 and out.max() < 1
    assert all(c <= 0 for c in MODEL.coefficients.values())  # more distortion never raises confidence


def test_suggestions_start_in_the_largest_unreliable_region_and_spread(pair):
    M, N, perm = pair
    # a disc of radius 0.15 sqrt(area) stays a disc: the tube is about 0.6 sqrt(area) round, so
    # a larger one wraps around it, and the most unreliable neighbourhood is where its two sides
    # meet, just outside it
    p2p, wrong = _planted(M, N, perm, radius=0.15)
    conf = map_confidence(M, N, p2p)
    picks = suggest_landmarks(N, conf, count=4)
    assert len(set(picks.tolist())) == 4
    assert picks[0] in set(wrong.tolist())
    D = landmark_distances(N, picks)[:, picks] / np.sqrt(N.area)
    assert D[np.triu_indices(4, 1)].min() > 0.1  # spread, not heaped in one place


def test_suggestions_of_a_reliable_map_follow_farthest_point_order_away_from_landmarks(pair):
    _, N, _ = pair
    landmarks = np.array([[0, 10], [1, 300]])
    picks = suggest_landmarks(N, np.ones(N.n_vertices), landmarks, count=3)
    d = landmark_distances(N, [10, 300]).min(axis=0)
    assert picks[0] == int(np.argmax(d))  # the farthest vertex from every landmark
    assert not set(picks.tolist()) & {10, 300}
    mass = unreliable_mass(N, np.ones(N.n_vertices))
    assert np.allclose(mass, 0.0)


def test_suggestions_refuse_bad_confidence(pair):
    _, N, _ = pair
    with pytest.raises(ValueError, match="one value per target vertex"):
        suggest_landmarks(N, np.ones(3))
    bad = np.ones(N.n_vertices)
    bad[4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        suggest_landmarks(N, bad)
    assert len(suggest_landmarks(N, np.ones(N.n_vertices), count=0)) == 0
