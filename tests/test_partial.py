"""Partial shapes end to end: a plane cut matched against its full shape, and ``-1`` (no counterpart)
through every writer and reader (map files, file order, reverse maps, PLY colours, sessions, CLI).

The shape is the bumpy torus cut by a plane to 70 % of its area (``cut_pair``,
``tests/partial_fixtures.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from meshes import bumpy_torus, write_off

from corrkit.shape import Shape


def test_the_cut_keeps_its_index_map_and_area(cut_pair):
    full, part, kept, _, _ = cut_pair
    assert abs(part.area / full.area - 0.7) < 0.01
    np.testing.assert_allclose(part.vertices, full.vertices[kept])
    assert len(np.unique(kept)) == len(kept) == part.n_vertices


@pytest.mark.parametrize("refiner", ["ifm", "zoomout"])
def test_a_partial_target_against_its_full_shape_recovers_the_identity_on_the_kept_part(cut_pair, refiner):
    """Partiality is detected (area ratio 0.70, the cut's boundary) and the kept part maps to itself:
    mean geodesic error under one mean edge length, at least half of the vertices exactly."""
    from corrkit.pipeline import run_match

    full, part, kept, D, lm = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(full, part, lm, "fmap", None, refiner, None, threads=1)
    assert result.final.info.get("partial") == "target"
    p2p = result.p2p
    assert (p2p >= 0).all()  # a partial target: every vertex of the part has a counterpart
    assert D[kept, p2p].mean() < edge, (D[kept, p2p].mean(), edge)
    assert (p2p == kept).mean() > 0.5


def test_a_partial_source_marks_the_missing_region_minus_one(cut_pair):
    """The full shape as target: vertices cut away from the source get -1 (precision >= 0.8,
    recall >= 0.9), and the others map to themselves within one edge length on average."""
    from corrkit.pipeline import run_match

    full, part, kept, D, lm = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(part, full, lm[:, ::-1], "fmap", None, "ifm", None, threads=1)
    assert result.final.info.get("partial") == "source"
    p2p = result.p2p
    has = np.zeros(full.n_vertices, bool)
    has[kept] = True
    marked = p2p < 0
    assert (marked & ~has).sum() / marked.sum() >= 0.8
    assert (marked & ~has).sum() / (~has).sum() >= 0.9
    ok = has & ~marked
    assert D[np.flatnonzero(ok), kept[p2p[ok]]].mean() < edge


def test_plain_matching_ignores_partiality_when_told(cut_pair):
    """``partial=off`` gives the complete-shape methods: no -1 and no partial record."""
    from corrkit.pipeline import run_match

    full, part, _, _, lm = cut_pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(part, full, lm[:, ::-1], "fmap", {"partial": "off"}, "zoomout", {"partial": "off"},
                           threads=1)
    assert (result.p2p >= 0).all() and not result.final.info.get("partial")


# -- -1 through every writer and reader -------------------------------------------------------------


@pytest.fixture()
def files(tmp_path):
    """The torus (source file has a duplicated and an isolated vertex, so cleaning changes the
    order) and a map with -1 at every third target vertex."""
    V, F = bumpy_torus(24, 12)
    n = len(V)
    V2 = np.vstack([V, V[5], [[4.0, 4.0, 4.0]]])
    F2 = F.copy()
    face = int(np.flatnonzero((F == 5).any(axis=1))[0])
    F2[face][F2[face] == 5] = n
    write_off(tmp_path / "src.off", V2, F2)
    write_off(tmp_path / "tgt.off", V, F)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        S, T = Shape.load(tmp_path / "src.off"), Shape.load(tmp_path / "tgt.off")
    p2p = np.roll(np.arange(T.n_vertices), 3) % S.n_vertices
    p2p[::3] = -1
    return S, T, p2p


def test_minus_one_survives_map_files_in_both_bases_and_npy(files, tmp_path):
    from corrkit.mapio import p2p_from_file_order, p2p_to_file_order, read_p2p, write_p2p

    S, T, p2p = files
    fo = p2p_to_file_order(p2p, S, T)
    assert (fo == -1).sum() == (p2p == -1).sum() and fo.max() < S.n_file_vertices
    np.testing.assert_array_equal(p2p_from_file_order(fo, S, T), p2p)
    for one_based in (False, True):
        path = write_p2p(tmp_path / f"m{int(one_based)}.txt", fo, one_based=one_based)
        text = path.read_text()
        assert "# -1: no counterpart" in text
        rows = np.loadtxt(path, dtype=np.int64)
        assert (rows == -1).sum() == (fo == -1).sum() and rows[rows >= 0].min() >= int(one_based)
        np.testing.assert_array_equal(read_p2p(path, T.n_file_vertices, S.n_file_vertices), fo)
    np.testing.assert_array_equal(read_p2p(write_p2p(tmp_path / "m.npy", fo), T.n_file_vertices), fo)
    # a plain 1-based list (no header) keeps -1 too
    (tmp_path / "plain.txt").write_text("\n".join(str(v + 1 if v >= 0 else -1) for v in fo))
    np.testing.assert_array_equal(read_p2p(tmp_path / "plain.txt", one_based=True), fo)
    with pytest.raises(Exception, match="outside|negative"):
        (tmp_path / "bad.txt").write_text("-2\n" + "0\n" * (len(fo) - 1))
        read_p2p(tmp_path / "bad.txt")


def test_minus_one_survives_exports_and_sessions(files, tmp_path):
    from test_export import _read_ply

    from corrkit.export import UNMATCHED_GREY, MatchBundle, bundle_from_session, export_all, read_session
    from corrkit.mapio import p2p_to_file_order, read_p2p

    S, T, p2p = files
    bundle = MatchBundle(S, T, p2p, np.eye(4), [[0, 1]], ["a"], "fmap", {}, "ifm", {})
    out = tmp_path / "exp"
    export_all(bundle, out, one_based=True)
    fo = p2p_to_file_order(p2p, S, T)
    np.testing.assert_array_equal(read_p2p(out / "src--tgt_target_to_source.txt"), fo)
    np.testing.assert_array_equal(np.load(out / "src--tgt_target_to_source.npy"), fo)
    rev = np.load(out / "src--tgt_source_to_target.npy")  # from the matched target vertices only
    assert (rev[S.removed] == -1).all() if S.removed.any() else (rev >= 0).all()
    matched_t = set(np.flatnonzero(fo >= 0).tolist())
    assert set(rev[rev >= 0].tolist()) <= matched_t
    _, _, colors = _read_ply(out / "src--tgt_target.ply")
    grey = np.all(np.abs(colors[:, :3] - UNMATCHED_GREY) < 0.01, axis=1)
    np.testing.assert_array_equal(grey, fo == -1)
    s = read_session(out / "src--tgt_session.json")
    np.testing.assert_array_equal(s.p2p_file, fo)
    np.testing.assert_array_equal(bundle_from_session(s).p2p, p2p)


def _cli(*args):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_minus_one_through_the_cli_match_export_and_ground_truth(cut_pair, tmp_path):
    """corrkit match of a partial source onto its full shape: the map file, the exports and the
    session carry the same -1 lines, and ``corrkit export`` of the session writes them again; a
    ground truth with -1 lines (no counterpart) is read and scored on the other lines."""
    from corrkit.export import read_session
    from corrkit.landmarks import write_landmarks
    from corrkit.mapio import read_p2p, write_p2p

    full, part, kept, _, lm = cut_pair
    write_off(tmp_path / "part.off", part.vertices, part.faces)
    write_off(tmp_path / "full.off", full.vertices, full.faces)
    write_landmarks(tmp_path / "lm.txt", lm[:, ::-1], ["a", "b", "c", "d"])
    gt = -np.ones(full.n_vertices, np.int64)
    gt[kept] = np.arange(len(kept))
    write_p2p(tmp_path / "gt.txt", gt)
    out, ses, exp = tmp_path / "map.txt", tmp_path / "s.json", tmp_path / "exp"
    r = _cli("match", tmp_path / "part.off", tmp_path / "full.off", "--landmarks", tmp_path / "lm.txt",
             "--gt", tmp_path / "gt.txt", "--refine", "ifm", "--out", out, "--export", exp, "--session", ses,
             "--threads", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    got = read_p2p(out, full.n_vertices, part.n_vertices)
    assert (got == -1).sum() > 0.2 * full.n_vertices
    assert (got[gt < 0] == -1).mean() > 0.9
    np.testing.assert_array_equal(read_p2p(exp / "part--full_target_to_source.txt"), got)
    np.testing.assert_array_equal(read_session(ses).p2p_file, got)
    again = tmp_path / "again"
    r = _cli("export", ses, again, "--only", "maps", "--one-based")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in (again / "part--full_target_to_source.txt").read_text().splitlines() if ln[:1] != "#"]
    assert lines.count("-1") == (got == -1).sum()
    np.testing.assert_array_equal(read_p2p(again / "part--full_target_to_source.txt"), got)


def test_confidence_of_a_partial_map_is_zero_where_unmatched(cut_pair):
    """map_confidence accepts -1 (no counterpart): 0 there, in [0, 1] elsewhere, landmarks at 1."""
    from corrkit.confidence import map_confidence

    full, part, kept, _, lm = cut_pair
    p2p = -np.ones(full.n_vertices, np.int64)
    p2p[kept] = np.arange(len(kept))
    conf = map_confidence(part, full, p2p, landmarks=lm[:, ::-1])
    unmatched = p2p < 0
    assert (conf[unmatched] == 0).all() and np.isfinite(conf).all()
    assert conf[~unmatched].mean() > 0.3 and (conf[lm[:, 0]] == 1).all()


# -- bodies of different sizes, few landmarks -------------------------------------------------------


@pytest.fixture(scope="module")
def smaller_cut(cut_pair):
    """The cut part scaled by 0.8 in length (a smaller body): its measured area ratio is 0.45, not 0.70."""
    full, part, kept, D, lm = cut_pair
    small = Shape(part.vertices * 0.8, part.faces, "small part")
    return full, small, kept, D, lm


def test_common_scale_rescales_the_part_to_the_given_ratio(smaller_cut):
    from corrkit.partial import Partiality, common_scale

    full, small, *_ = smaller_cut
    measured = small.area / full.area
    assert abs(measured - 0.7 * 0.64) < 0.01
    for ratio in (measured, 0.7):
        M, N = common_scale(full, small, Partiality("target", ratio))
        assert abs(M.mass.sum() - 1.0) < 1e-9 and abs(N.mass.sum() - ratio) < 1e-9
        # lengths in one unit: the part's geodesic scale follows the ratio
        assert abs(N.scale / M.scale - np.sqrt(ratio * full.area / small.area)) < 1e-9


def test_the_area_ratio_read_off_a_map_sees_through_a_change_of_size(smaller_cut):
    """The true map of the smaller cut gives back its 70 % of the full shape (not the measured 45 %)."""
    from corrkit.partial import map_area_ratio

    full, small, kept, _, _ = smaller_cut
    ratio = map_area_ratio(small, full, np.arange(small.n_vertices), kept)
    assert abs(ratio - 0.7) < 0.05, ratio
    # a partial source: the same correspondences read from the full side
    assert abs(map_area_ratio(small, full, np.arange(small.n_vertices)[::-1], kept[::-1]) - 0.7) < 0.05


@pytest.mark.parametrize("refiner", ["ifm", "zoomout"])
def test_a_smaller_cut_with_two_landmarks_recovers_the_identity(smaller_cut, refiner):
    """Two landmarks on the part: the landmark-geodesic start, with the area ratio read off its map,
    recovers the identity within one edge length, and the ratio (0.70 plus the margin) within 0.05."""
    from corrkit.pipeline import run_match

    full, small, kept, D, lm = smaller_cut
    edge = full.mean_edge_length / np.sqrt(full.area)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(full, small, lm[:2], "fmap", {"partial": "target"}, refiner, None, threads=1)
    assert result.init.info["start"].startswith("landmark geodesics")
    assert D[kept, result.init.p2p].mean() < 3 * edge  # the start alone is already close
    from corrkit.partial_init import RATIO_MARGIN

    expected = 0.7 * (1 + RATIO_MARGIN)  # read off the start (not the measured 0.45), raised by the margin
    assert abs(result.init.info["partial"]["ratio"] - expected) < 0.05
    assert result.final.info["partial_ratio"] == result.init.info["partial"]["ratio"]  # the refiner keeps it
    assert D[kept, result.p2p].mean() < edge, (D[kept, result.p2p].mean(), edge)


def test_the_partial_functional_map_is_still_there_on_request(smaller_cut):
    """``partial_start=pfm`` fits the partial functional map even with landmarks (no geodesic start)."""
    from corrkit.pipeline import initial_map

    full, small, _, _, lm = smaller_cut
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        init = initial_map(full, small, lm, "fmap", {"partial": "target", "partial_start": "pfm"})
    assert "start" not in init.info and init.info["descriptors"] > 0


def test_side_terms_tell_a_point_from_its_mirror_image():
    """On a plane with two landmarks on the x axis, points at (x, y) and (x, -y) have the same
    distances to both but side terms of opposite signs (+ above the axis for a +z normal)."""
    from corrkit.partial_init import _side_terms

    n = 21
    xs, ys = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])  # counter-clockwise: normal +z
    plane = Shape(V, F, "plane")
    left, right = np.array([-0.5, 0, 0]), np.array([0.5, 0, 0])
    X = np.stack([np.linalg.norm(V - left, axis=1), np.linalg.norm(V - right, axis=1)], axis=1)
    side = _side_terms(plane, X)[:, 0]
    above, below = idx[15, 10], idx[5, 10]  # (0, 0.5) and (0, -0.5)
    assert np.allclose(X[above], X[below])
    assert side[above] > 0.5 and side[below] < -0.5


def test_grown_anchors_fix_a_two_landmark_start_that_the_landmarks_alone_get_wrong(cut_pair):
    """Two landmarks on the 70 % cut (seed 2 draw): their distances and side terms alone leave the
    far side of the torus ambiguous (mean start error over 2 edge lengths); the start that grows 16
    anchors from them (the default) is within one edge length, and partial-aware IFM from it too."""
    from corrkit.pipeline import initial_map, run_match

    full, part, kept, D, _ = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    on = np.random.default_rng(2).choice(len(kept), 2, replace=False)
    lm = np.stack([kept[on], on], axis=1)
    errors = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for anchors in (0, 16):
            init = initial_map(full, part, lm, "fmap", {"partial_anchors": anchors})
            assert init.info["start"] == "landmark geodesics" and init.info["anchors"] == anchors
            errors[anchors] = D[kept, init.p2p].mean() / edge
        result = run_match(full, part, lm, "fmap", None, "ifm", None, threads=1)
    assert errors[0] > 2.0 and errors[16] < 1.0, errors
    assert D[kept, result.p2p].mean() < edge


def test_a_final_map_far_more_distorted_than_the_start_gives_way_to_the_start(cut_pair):
    """``keep_better_start``: a final state whose map is the true one stays; one whose map is a
    shuffle (distortion far above the start's) is replaced by the start, flagged in its info."""
    from corrkit.maps import RefineState
    from corrkit.partial_refine import keep_better_start

    full, part, kept, _, _ = cut_pair
    rng = np.random.default_rng(1)
    start = kept.copy()
    start[rng.choice(len(kept), 40, replace=False)] = rng.integers(0, full.n_vertices, 40)  # a few errors

    def run(final_map):
        states = [RefineState(0, 10, np.eye(3), 0.0, _p2p=start),
                  RefineState(1, 20, np.eye(3), 0.0, final=True, info={"k_N": 20}, _p2p=final_map)]
        return list(keep_better_start(iter(states), part, full, start, refit=lambda p2p, shape: np.full(shape, 7.0)))

    good = run(kept)
    assert len(good) == 2 and good[-1].final and good[-1].p2p is kept
    assert not good[-1].info["start_check"]["kept_start"]
    shuffled = run(rng.integers(0, full.n_vertices, len(kept)))
    check = shuffled[-1].info["start_check"]
    assert shuffled[-1].final and check["kept_start"] and check["final"] - check["start"] > 0.03
    np.testing.assert_array_equal(shuffled[-1].p2p, start)
    assert shuffled[-1].info["k_N"] == 20  # the rest of the final state's record is kept
    np.testing.assert_array_equal(shuffled[-1].C, np.full((3, 3), 7.0))  # C refitted to the start map
    np.testing.assert_array_equal(good[-1].C, np.eye(3))


def test_a_kept_start_carries_the_functional_map_of_the_start_map(cut_pair, monkeypatch):
    """When the partial IFM's final map gives way to its start, the final state's ``C`` is the start
    map's own functional map ``Phi_N^T A_N Pi Phi_M`` (in the pair's common scale, at the final
    state's size), not the last IFM step's, so ``C`` and ``p2p`` describe one map."""
    import functools
    import warnings

    from corrkit import partial_refine
    from corrkit.maps import p2p_to_fmap
    from corrkit.partial import Partiality, common_scale
    from corrkit.pipeline import run_match

    full, part, kept, _, lm = cut_pair
    # a negative gap: every final map gives way to its start
    monkeypatch.setattr(partial_refine, "keep_better_start",
                        functools.partial(partial_refine.keep_better_start, gap=-1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(full, part, lm, "fmap", {"partial": "target"}, "ifm", None, threads=1)
    final = result.final
    assert final.info["start_check"]["kept_start"]
    ratio = final.info["partial_ratio"]
    M, N = common_scale(full, part, Partiality("target", ratio))
    kN, kM = final.C.shape
    expected = p2p_to_fmap(final.p2p, M.eigenbasis(kM)[1], N.eigenbasis(kN)[1], N.mass)
    np.testing.assert_allclose(final.C, expected, atol=1e-10)
