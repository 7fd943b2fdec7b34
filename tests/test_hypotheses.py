"""Initial hypotheses and their ground-truth-free selection (issue 16), on small analytic meshes.

The symmetric body is a deformed icosphere that is exactly mirror-symmetric in y and has no other
(intrinsic) symmetry: its +x end is fatter and it carries a bump on the +z side. Against a permuted,
rotated copy of itself, the identity and the mirror map are both isometries; only the identity
preserves orientation.
"""

import numpy as np
import pytest
from meshes import icosphere, permuted_copy
from scipy.spatial import cKDTree

from corrkit.hypotheses import DescriptorFit, SampledPair, coarse_zoomout, ordered_sign_vectors
from corrkit.map_scores import SampleGeometry, orientation
from corrkit.shape import Shape

K_EIG = 60


def symmetric_body(subdivisions: int = 3):
    """``(V, F, mirror)``: the y-symmetric body and the vertex permutation of its mirror image."""
    V, F = icosphere(subdivisions)
    x, y, z = V.T
    bump = 0.6 * np.exp(-((x - 0.35) ** 2 + y**2) / 0.08) * np.clip(z, 0, None) ** 2
    W = np.stack([1.8 * x, 0.7 * y * (1 + 0.35 * x), 0.5 * z + bump], axis=1)
    d, mirror = cKDTree(W).query(W * [1.0, -1.0, 1.0])
    assert d.max() < 1e-12  # the mesh is exactly symmetric
    return W, F, mirror


@pytest.fixture(scope="module")
def body_pair():
    """Source = the body; target = a permuted copy, rotated and moved. ``perm[j]`` is the source
    vertex of target vertex j, ``mirror[perm[j]]`` its mirror image."""
    V, F, mirror = symmetric_body()
    V2, F2, perm = permuted_copy(V, F, seed=1)
    Q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1  # a rotation: a reflection would reverse the orientation
    M, N = Shape(V, F, "body"), Shape(V2 @ Q.T + [0.3, -1.0, 2.0], F2, "copy")
    for s in (M, N):
        s.eigenbasis(K_EIG, use_cache=False)
    return M, N, perm, mirror


def _errors(M, p2p, perm, mirror):
    """Mean distance of the matches to the true and to the mirrored matches, in units of the body's size."""
    scale = np.sqrt(M.area)
    true = np.linalg.norm(M.vertices[p2p] - M.vertices[perm], axis=1).mean() / scale
    mirrored = np.linalg.norm(M.vertices[p2p] - M.vertices[mirror[perm]], axis=1).mean() / scale
    return true, mirrored


def test_sign_vectors_nearest_to_the_fit_first():
    ref = np.array([0.9, -0.7, 0.2, 0.5, -0.1, 0.3])
    out = ordered_sign_vectors(ref, 32)
    assert len(out) == 32 and len(set(out)) == 32
    assert all(len(s) == 6 and s[0] == 1 for s in out)
    assert out[0] == (1, -1, 1, 1, -1, 1)  # the fit's own signs
    hamming = [int(np.sum(np.array(s) != np.array(out[0]))) for s in out]
    assert hamming == sorted(hamming) and hamming[1:6] == [1] * 5
    assert out[1] == (1, -1, 1, 1, -1, -1)  # single flips: highest eigenfunction first
    assert len(ordered_sign_vectors(ref, 5)[0]) == 4  # 2^3 >= 5 vectors need three free signs


def test_descriptor_fit_reproduces_descriptor_fmap_and_priors_hold(body_pair):
    from corrkit.initial import descriptor_fmap

    M, N, _, _ = body_pair
    fit = DescriptorFit.build(M, N, k=12, values={"descriptor_k": K_EIG})
    ref = descriptor_fmap(M, N, None, k=12, descriptor_k=K_EIG).C
    np.testing.assert_allclose(fit.solve(), ref, atol=1e-9)
    signs = np.array([1.0, -1.0, 1.0, -1.0, -1.0])
    C = fit.solve(signs, prior_k=5, w_prior=1e6)  # a very strong prior pins the first five columns
    np.testing.assert_allclose(C[:, :5], np.eye(12)[:, :5] * signs, atol=1e-3)
    flipped = fit.solve(orient_sign=-1.0)
    assert not np.allclose(flipped, fit.solve())


def test_orientation_score_separates_the_identity_from_the_mirror(body_pair):
    M, N, perm, mirror = body_pair
    pair = SampledPair.build(M, N, 20, samples=150)
    geom = SampleGeometry.build(pair)
    # the sampled maps of the exact identity and of the exact mirror map
    src_of_target_sample = perm[pair.idx_N]
    to_sample = cKDTree(M.vertices[pair.idx_M])
    q_id = to_sample.query(M.vertices[src_of_target_sample])[1]
    q_mirror = to_sample.query(M.vertices[mirror[src_of_target_sample]])[1]
    assert orientation(geom, q_id) > 0.95
    assert orientation(geom, q_mirror) < 0.05


def test_coarse_zoomout_keeps_an_exact_map(body_pair):
    M, N, perm, mirror = body_pair
    pair = SampledPair.build(M, N, 30, samples=200)
    # the exact functional map of the identity, from the dense ground truth
    evM, phM = M.eigenbasis(12)
    evN, phN = N.eigenbasis(12)
    C_true = phN.T @ (N.mass[:, None] * phM[perm])
    C, q = coarse_zoomout(pair, C_true, 30, 6)
    assert C.shape == (30, 30)
    true, mirrored = _errors(M, pair.dense(C), perm, mirror)
    assert true < 0.02 < mirrored
