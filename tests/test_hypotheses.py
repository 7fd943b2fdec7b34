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

from corrkit.descriptor_fit import DescriptorFit
from corrkit.hypotheses import ordered_sign_vectors
from corrkit.map_scores import SampleGeometry, orientation
from corrkit.sampled_pair import SampledPair, coarse_zoomout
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


def rotated_body_pair():
    """Source = the body; target = a permuted copy, rotated and moved. ``perm[j]`` is the source
    vertex of target vertex j, ``mirror[perm[j]]`` its mirror image. Returns ``(M, N, perm, mirror)``."""
    V, F, mirror = symmetric_body()
    V2, F2, perm = permuted_copy(V, F, seed=1)
    Q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1  # a rotation: a reflection would reverse the orientation
    M, N = Shape(V, F, "body"), Shape(V2 @ Q.T + [0.3, -1.0, 2.0], F2, "copy")
    for s in (M, N):
        s.eigenbasis(K_EIG, use_cache=False)
    return M, N, perm, mirror


@pytest.fixture(scope="module")
def body_pair():
    """:func:`rotated_body_pair`, once per module."""
    return rotated_body_pair()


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


def _sampled_identity_and_mirror(M, pair, perm, mirror):
    """The sampled maps ``(q_id, q_mirror)`` of the exact identity and of the exact mirror map."""
    src_of_target_sample = perm[pair.idx_N]
    to_sample = cKDTree(M.vertices[pair.idx_M])
    return (to_sample.query(M.vertices[src_of_target_sample])[1],
            to_sample.query(M.vertices[mirror[src_of_target_sample]])[1])


def test_orientation_score_separates_the_identity_from_the_mirror(body_pair):
    M, N, perm, mirror = body_pair
    pair = SampledPair.build(M, N, 20, samples=150)
    geom = SampleGeometry.build(pair)
    q_id, q_mirror = _sampled_identity_and_mirror(M, pair, perm, mirror)
    assert orientation(geom, q_id) > 0.95
    assert orientation(geom, q_mirror) < 0.05


def test_orientation_score_separates_the_mirror_on_a_point_cloud_target(body_pair):
    # the target as a point cloud (its vertices only): the score must use the cloud's own normals,
    # not its (absent) faces, whose zero normals scored every map 0 (flip13: a mirror re-fit won)
    M, N, perm, mirror = body_pair
    cloud = Shape(N.vertices, np.zeros((0, 3), dtype=np.int64), "copy cloud")
    cloud.eigenbasis(K_EIG, use_cache=False)
    pair = SampledPair.build(M, cloud, 20, samples=150)
    geom = SampleGeometry.build(pair)
    q_id, q_mirror = _sampled_identity_and_mirror(M, pair, perm, mirror)
    assert orientation(geom, q_id) > 0.9
    assert orientation(geom, q_mirror) < 0.1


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


def test_search_matches_the_symmetric_body_to_the_identity_not_its_mirror(body_pair):
    from corrkit.initial import descriptor_fmap

    M, N, perm, mirror = body_pair
    init = descriptor_fmap(M, N, None, descriptor_k=K_EIG)  # default: search=auto, on without landmarks
    search = init.info["search"]
    assert len(search["candidates"]) == 33 and search["candidates"][0]["label"] == "fit"
    true, mirrored = _errors(M, init.p2p, perm, mirror)
    assert true < 0.1 < 0.2 < mirrored
    assert search["candidates"][search["selected"]]["orientation"] > 0.9


def _sign_flipped(C: np.ndarray, signs) -> np.ndarray:
    d = np.ones(len(C))
    d[: len(signs)] = signs
    return np.diag(d) @ C


def test_selection_picks_a_planted_correct_hypothesis_among_wrong_ones(body_pair):
    from corrkit.hypotheses import Candidate, select
    from corrkit.sampled_pair import refine_candidates

    M, N, perm, mirror = body_pair
    k = 8
    evM, phM = M.eigenbasis(k)
    evN, phN = N.eigenbasis(k)

    def fmap_of(p2p):  # the k x k functional map of a pointwise map (target vertex -> source vertex)
        return phN.T @ (N.mass[:, None] * phM[p2p])

    C_true = fmap_of(perm)
    scrambled = fmap_of(np.random.default_rng(0).permutation(len(perm)))
    wrong = [Candidate("mirror", fmap_of(mirror[perm])), Candidate("scrambled", scrambled)] + [
        Candidate(f"flip {s}", _sign_flipped(C_true, s))
        for s in ([1, -1, 1, 1], [1, 1, -1, 1], [1, 1, 1, -1], [1, -1, -1, 1], [1, -1, 1, -1, -1], [1, 1, -1, -1, 1])]
    planted = 4
    candidates = wrong[:planted] + [Candidate("true", C_true)] + wrong[planted:]
    pair = SampledPair.build(M, N, 24, samples=300)
    geom = SampleGeometry.build(pair, distances=False)
    refine_candidates(pair, geom, candidates, 24, 4)
    # the wrong hypotheses stay wrong after the coarse refinement (else the test would prove nothing)
    for c in wrong:
        true, _ = _errors(M, pair.dense(c.C), perm, mirror)
        assert true > 0.05, c.label
    assert select(candidates) == planted
    assert candidates[planted].score == min(c.score for c in candidates)


def test_search_is_deterministic_for_a_fixed_seed(body_pair):
    from corrkit.initial import descriptor_fmap

    M, N, _, _ = body_pair
    runs = [descriptor_fmap(M, N, None, descriptor_k=K_EIG, search="on", seed=seed, hypotheses=8)
            for seed in (5, 5, 6)]
    a, b, c = runs
    assert np.array_equal(a.C, b.C) and np.array_equal(a.p2p, b.p2p)
    assert a.info["search"]["candidates"] == b.info["search"]["candidates"]
    assert len(a.info["search"]["candidates"]) == 9
    # another seed draws other samples: the scores change
    assert a.info["search"]["candidates"] != c.info["search"]["candidates"]


def test_search_modes_landmarks_and_refine_states(body_pair):
    from corrkit.errors import ParameterError
    from corrkit.initial import descriptor_fmap
    from corrkit.pipeline import refine

    M, N, perm, _ = body_pair
    rows = np.array([0, 100, 200, 300, 400])
    landmarks = np.stack([perm[rows], rows], axis=1)
    off = descriptor_fmap(M, N, None, descriptor_k=K_EIG, search="off")
    assert "search" not in off.info
    assert "search" not in descriptor_fmap(M, N, landmarks, descriptor_k=K_EIG).info  # auto: off with 5 or more
    assert "search" in descriptor_fmap(M, N, landmarks[:4], descriptor_k=K_EIG, hypotheses=4).info
    on = descriptor_fmap(M, N, landmarks, descriptor_k=K_EIG, search="on", hypotheses=4)
    assert len(on.info["search"]["candidates"]) == 5
    assert np.array_equal(on.p2p[landmarks[:, 1]], landmarks[:, 0])  # the landmarks hold
    with pytest.raises(ParameterError, match="search"):
        descriptor_fmap(M, N, None, descriptor_k=K_EIG, search="yes")
    states = list(refine(M, N, on, "zoomout", {"k_max": 40, "k_step": 5}))
    assert all(s.info["search"] is on.info["search"] for s in states)
    assert all("search" not in s.info for s in refine(M, N, off, "zoomout", {"k_max": 40, "k_step": 5}))


def test_match_debug_prints_the_candidates(tmp_path, body_pair):
    import subprocess
    import sys

    from meshes import write_off

    M, N, _, _ = body_pair
    write_off(tmp_path / "a.off", M.vertices, M.faces)
    write_off(tmp_path / "b.off", N.vertices, N.faces)
    a, b = str(tmp_path / "a.off"), str(tmp_path / "b.off")
    out = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", a, b,
                          "--out", str(tmp_path / "map.txt"), "--refine", "zoomout", "--set", "k_max=40",
                          "--set", "init.hypotheses=4", "--debug"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "hypothesis search: 5 candidates, selected" in out.stderr
    assert out.stderr.count("signs ") >= 4


def test_one_landmark_on_the_plane_of_symmetry_still_searches_and_is_not_mirrored(body_pair):
    """A few landmarks do not rule out the mirror image, so ``search="auto"`` still searches."""
    from corrkit.initial import SEARCH_MAX_LANDMARKS, descriptor_fmap

    M, N, perm, mirror = body_pair
    inv = np.argsort(perm)
    on_plane = np.flatnonzero(mirror == np.arange(M.n_vertices))  # source vertices the mirror fixes
    assert len(on_plane) and SEARCH_MAX_LANDMARKS == 4
    for count in (1, 2):
        src = on_plane[:: max(len(on_plane) // count, 1)][:count]
        landmarks = np.stack([src, inv[src]], axis=1)
        init = descriptor_fmap(M, N, landmarks, descriptor_k=K_EIG)
        assert "search" in init.info
        assert np.array_equal(init.p2p[landmarks[:, 1]], landmarks[:, 0])
        true, mirrored = _errors(M, init.p2p, perm, mirror)
        assert true < 0.1 and mirrored > 2 * true + 0.05


def _scored(label, embedding, laplacian, orientation=0.9, landmarks=None):
    from corrkit.hypotheses import Candidate

    scores = {"embedding": embedding, "laplacian": laplacian, "orientation": orientation, "coverage": 0.8}
    if landmarks is not None:
        scores["landmarks"] = landmarks
    return Candidate(label, np.eye(2), scores=scores)


def test_a_candidate_that_agrees_with_the_landmarks_beats_a_slightly_better_one_that_contradicts_them():
    from corrkit.hypotheses import select

    # 'mirror' has the best embedding and Laplacian residuals and keeps the orientation, but sends
    # the landmarks far from their partners; 'agrees' is slightly worse on both and fits them
    plain = [("mirror", 1.00, 0.040, 0.62), ("agrees", 1.03, 0.041, 0.04), ("scrambled", 1.40, 0.060, 0.45),
             ("other", 1.10, 0.050, 0.50)]
    without = [_scored(name, e, lap) for name, e, lap, _ in plain]
    assert without[select(without)].label == "mirror"  # the landmark-free rank keeps the contradicting map
    with_lm = [_scored(name, e, lap, landmarks=r) for name, e, lap, r in plain]
    assert with_lm[select(with_lm)].label == "agrees"
    # the landmark term is what decides: the other scores are the same
    assert [c.scores["embedding"] for c in with_lm] == [c.scores["embedding"] for c in without]


def test_landmark_residuals_tell_the_identity_from_the_mirror_in_the_coarse_ranking(body_pair):
    from corrkit.hypotheses import Candidate, select
    from corrkit.map_scores import LandmarkGeometry, landmark_residuals
    from corrkit.sampled_pair import refine_candidates

    M, N, perm, mirror = body_pair
    k = 8
    evM, phM = M.eigenbasis(k)
    evN, phN = N.eigenbasis(k)
    inv = np.argsort(perm)

    def fmap_of(p2p):
        return phN.T @ (N.mass[:, None] * phM[p2p])

    # two landmarks far from the plane of symmetry (y = 0), on opposite sides
    y = M.vertices[:, 1]
    src = np.array([int(np.argmax(y)), int(np.argmin(y))])
    landmarks = np.stack([src, inv[src]], axis=1)
    pair = SampledPair.build(M, N, 24, samples=300)
    geom = SampleGeometry.build(pair, distances=False)
    lm = LandmarkGeometry.build(pair, landmarks)
    candidates = [Candidate("mirror", fmap_of(mirror[perm])), Candidate("true", fmap_of(perm))]
    refine_candidates(pair, geom, candidates, 24, 4, lm)
    res = {c.label: landmark_residuals(lm, c.q) for c in candidates}
    assert res["true"].max() < 0.05 < 0.2 < res["mirror"].min()
    assert candidates[1].scores["landmarks"] == pytest.approx(res["true"].mean())
    # with the orientation gate off, the landmarks alone pick the identity over its mirror (an isometry too)
    assert select(candidates, min_orientation=0.0) == 1


def test_search_records_the_landmarks_and_is_deterministic_with_them(body_pair):
    from corrkit.hypotheses import format_search
    from corrkit.initial import descriptor_fmap

    M, N, perm, _ = body_pair
    inv = np.argsort(perm)
    landmarks = np.stack([np.array([10, 500]), inv[[10, 500]]], axis=1)
    runs = [descriptor_fmap(M, N, landmarks, descriptor_k=K_EIG, hypotheses=8, seed=seed) for seed in (2, 2, 3)]
    search = runs[0].info["search"]
    assert search["n_landmarks"] == 2 and search["landmarks"] == landmarks.tolist()
    assert all(np.isfinite(c["landmarks"]) and c["landmarks"] >= 0 for c in search["candidates"])
    assert "landmarks" in format_search(search).splitlines()[1]
    a, b, c = runs
    assert np.array_equal(a.C, b.C) and np.array_equal(a.p2p, b.p2p)
    assert a.info["search"]["candidates"] == b.info["search"]["candidates"]
    assert a.info["search"]["candidates"] != c.info["search"]["candidates"]
    # without landmarks nothing about them is recorded and the rank is the landmark-free one
    plain = descriptor_fmap(M, N, None, descriptor_k=K_EIG, hypotheses=8, seed=2).info["search"]
    assert "n_landmarks" not in plain and all("landmarks" not in c for c in plain["candidates"])


def test_wks_band_prefers_the_planted_map_over_an_orientation_preserving_turn(body_pair):
    """The search's left-right swaps on human bodies are turns: orientation-preserving maps that the
    low-frequency scores rank like the true map. On the body, the turn by 180 degrees about the x
    axis is an isometry except at the bump; the WKS band residual sees the bump, the orientation
    score does not, and the rank with the band term picks the planted map."""
    from corrkit.hypotheses import Candidate, coarse_rank
    from corrkit.map_scores import DescriptorBand, band_residual, ranking_scores

    M, N, perm, mirror = body_pair
    pair = SampledPair.build(M, N, 30, samples=300)
    geom = SampleGeometry.build(pair, distances=False)
    band = DescriptorBand.build(pair, k=K_EIG)
    to_sample = cKDTree(M.vertices[pair.idx_M])
    src = M.vertices[perm[pair.idx_N]]
    q_true = to_sample.query(src)[1]
    q_turn = to_sample.query(src * [1.0, -1.0, -1.0])[1]
    q_mirror = to_sample.query(M.vertices[mirror[perm[pair.idx_N]]])[1]
    assert orientation(geom, q_turn) > 0.9  # the gate cannot see the turn
    assert band_residual(band, q_true) < 0.5 * band_residual(band, q_turn)
    assert band_residual(band, q_mirror) < 0.5 * band_residual(band, q_turn)  # the mirror is an isometry
    cands = []
    for label, q in (("turn", q_turn), ("true", q_true)):
        C = pair.fmap(q, 30)
        c = Candidate(label, C, C=C, q=q, scores=ranking_scores(pair, geom, C, q, band=band))
        cands.append(c)
    without = coarse_rank([Candidate(c.label, c.C0, c.C, c.q, scores={k: v for k, v in c.scores.items()
                                                                      if k != "wks_band"}) for c in cands])
    with_band = coarse_rank(cands, band_tolerance=10.0)  # a wide tolerance: the two are not near-equals here
    assert with_band[1] < with_band[0]
    # the band term is what decides: it moves the turn back by more than the low-frequency scores separate them
    assert with_band[0] - with_band[1] > without[0] - without[1]


def test_wks_band_breaks_only_near_ties_of_the_rank():
    from corrkit.hypotheses import Candidate, coarse_rank, select

    def cands(with_band: bool):
        # ranks (emb/median + lap/median): 2.0, 2.04, 2.6 and a gated mirror image; band: worst for the first
        rows = [(1.0, 1.0, 0.9, 0.5), (1.02, 1.02, 0.9, 0.2), (1.3, 1.3, 0.9, 0.1), (0.5, 0.5, 0.1, 0.05)]
        out = []
        for emb, lap, ori, band in rows:
            scores = {"embedding": emb, "laplacian": lap, "orientation": ori}
            if with_band:
                scores["wks_band"] = band
            out.append(Candidate("c", np.eye(2), scores=scores))
        return out

    assert select(cands(False)) == 0
    # within 5 % of the best rank the lower band residual wins; the third (30 % behind) and the
    # mirror image (below the orientation gate), with lower band residuals still, do not
    assert select(cands(True), band_tolerance=0.05) == 1
    v = coarse_rank(cands(True), band_tolerance=0.05)
    assert v[1] < v[0] < v[2] < v[3]
    assert select(cands(True), band_tolerance=0.0) == 0  # no tolerance: the rank of before
    assert select(cands(True), band_tolerance=0.5) == 2


def _twisted(points: np.ndarray) -> np.ndarray:
    """The body's points turned about its long (x) axis by an angle growing from 0 at x = -0.3 to
    180 degrees at x = -1.1: a map that keeps the orientation everywhere and twists the thin end."""
    th = np.pi * np.clip((-0.3 - points[:, 0]) / 0.8, 0.0, 1.0)
    c, s = np.cos(th), np.sin(th)
    x, y, z = points.T
    return np.stack([x, c * y - s * z, s * y + c * z], axis=1)


def test_twist_score_sees_a_twist_that_the_orientation_score_cannot(body_pair):
    from corrkit.map_scores import twist_score

    M, N, perm, _ = body_pair
    pair = SampledPair.build(M, N, 30, samples=500)
    geom = SampleGeometry.build(pair, distances=False)
    to_sample = cKDTree(M.vertices[pair.idx_M])
    src = M.vertices[perm[pair.idx_N]]
    q_true, q_twist = to_sample.query(src)[1], to_sample.query(_twisted(src))[1]
    assert orientation(geom, q_twist) > 0.95 and orientation(geom, q_true) > 0.95
    t_true, t_twist = twist_score(pair, q_true), twist_score(pair, q_twist)
    assert t_twist > 1.5 * t_true
    assert twist_score(pair, q_true) == t_true  # deterministic


def test_twist_rerank_picks_the_untwisted_candidate_among_near_equals(body_pair):
    """A planted twisted candidate ranks 3 % ahead of the true one on the coarse scores; the twist
    re-ranking picks the true one, leaves a third candidate far behind, and does nothing with
    weight 0 or on an isometric copy (band residual below the floor)."""
    from corrkit.hypotheses import WKS_BAND_FLOOR, Candidate, twist_rerank

    M, N, perm, mirror = body_pair
    k = 30
    phM, phN = M.eigenbasis(k)[1], N.eigenbasis(k)[1]
    to_vertex = cKDTree(M.vertices)

    def candidate(label, p2p, score, band=0.1):
        C = phN.T @ (N.mass[:, None] * phM[p2p])
        sampled = SampledPair.build(M, N, k, samples=300)
        c = Candidate(label, C, C=C, q=sampled.match(C), scores={"wks_band": band})
        c.score = score
        return c

    twisted = to_vertex.query(_twisted(M.vertices[perm]))[1]

    def pool(band=0.1):
        return [candidate("twisted", twisted, 1.00, band), candidate("true", perm, 1.03, band),
                candidate("mirror", mirror[perm], 3.0, band)]

    cands = pool()
    assert twist_rerank(M, N, cands, samples=500) == 1
    assert cands[1].scores["twist"] < cands[0].scores["twist"]
    assert cands[2].score > max(cands[0].score, cands[1].score)  # the rest stays behind the finalists
    assert twist_rerank(M, N, pool(), samples=500, weight=0.0) == 0
    assert twist_rerank(M, N, pool(0.5 * WKS_BAND_FLOOR), samples=500) == 0
    again = pool()
    twist_rerank(M, N, again, samples=500)
    assert [c.score for c in again] == [c.score for c in cands]  # deterministic
