"""Round-13 review (docs/studies/review13.md): core defects found by running the round-12/13 changes."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from meshes import icosphere

from corrkit.errors import LandmarkError, MapError
from corrkit.shape import Shape


@pytest.fixture(scope="module")
def sphere_pair():
    V, F = icosphere(2)
    return Shape(V, F, "a"), Shape(V * 1.01, F, "b")


def _gt_args(*paths) -> argparse.Namespace:
    return argparse.Namespace(gt=[str(p) for p in paths], gt_one_based=False)


def test_two_vts_ground_truth_names_the_line_that_does_not_fit(tmp_path, sphere_pair):
    """``--gt SRC.vts TGT.vts`` with a -1 line said 'names target vertex 161 (0-based) but the target
    mesh has 162 vertices' (it quoted the largest index, which fits, not the one that does not)."""
    from corrkit.cli_match import _read_ground_truth

    M, N = sphere_pair
    n = M.n_vertices
    src = tmp_path / "a.vts"
    src.write_text("\n".join(str(i + 1) for i in range(n)) + "\n")
    holed = tmp_path / "b.vts"
    holed.write_text("\n".join(["5", "-1"] + [str(i + 1) for i in range(2, n)]) + "\n")
    with pytest.raises(MapError) as e:
        _read_ground_truth(_gt_args(src, holed), M, N)
    text = str(e.value)
    assert "line 2" in text and "-1" in text and f"vertex {n - 1}" not in text
    beyond = tmp_path / "c.vts"
    beyond.write_text("\n".join([str(n + 7)] + [str(i + 1) for i in range(1, n)]) + "\n")
    with pytest.raises(MapError) as e:
        _read_ground_truth(_gt_args(src, beyond), M, N)
    assert "line 1" in str(e.value) and f"vertex {n + 6} (0-based)" in str(e.value)
    good = _read_ground_truth(_gt_args(src, src), M, N)
    np.testing.assert_array_equal(good[0], np.arange(n))


def test_the_apps_two_vts_ground_truth_says_which_line_holds_minus_one(tmp_path, sphere_pair):
    """The app refused a -1 line of a .vts pair as 'ground-truth source index -1 is out of range: the
    file has 162 vertices', which names no line and suggests the wrong mesh."""
    from corrkit_app.files import read_ground_truth

    M, N = sphere_pair
    n = M.n_vertices
    src = tmp_path / "a.vts"
    src.write_text("\n".join(["-1"] + [str(i + 1) for i in range(1, n)]) + "\n")
    tgt = tmp_path / "b.vts"
    tgt.write_text("\n".join(str(i + 1) for i in range(n)) + "\n")
    with pytest.raises(MapError) as e:
        read_ground_truth([src, tgt], M, N)
    assert "line 1 holds -1" in str(e.value) and "out of range" not in str(e.value)
    assert read_ground_truth([tgt, tgt], M, N).n_rows == n


def test_the_escalation_parameters_help_names_only_the_sources_it_probes():
    """The ``escalate_below`` help said it also probes 'the next candidates', a study source that is not
    among :data:`corrkit.escalation.ESCALATE_SOURCES` (round 12 left it out)."""
    from corrkit.escalation import ESCALATE_SOURCES
    from corrkit.registry import registry

    spec = registry().get("initialiser", "fmap")
    text = next(p for p in spec.params if p.name == "escalate_below").help
    assert ("next candidates" in text) == ("next" in ESCALATE_SOURCES)
    assert "reverse direction" in text and "other descriptor" in text
    assert "confidence_finalists 0 or 1" in text  # escalate() needs the confidence check's record


def _two_piece_target(folder):
    """A torus (800 vertices) and the same torus stretched, with a smaller torus beside it (200 vertices)."""
    from app_fixtures import _write_off, torus

    V, F = torus()
    v2, f2 = torus(20, 10, R=0.3, r=0.1)
    src, tgt = folder / "one.off", folder / "two.off"
    _write_off(src, V, F)
    _write_off(tgt, np.vstack([V * [1.2, 1.0, 1.0], v2 + [4.0, 0.0, 0.0]]), np.vstack([F, f2 + len(V)]))
    return src, tgt, len(V), len(v2)


def test_the_confidence_file_gives_0_where_the_map_file_gives_minus_1(tmp_path):
    """Target vertices of a dropped piece are -1 in the map file, but the confidence file gave them
    their nearest kept vertex's confidence (0.70-0.77, above the map's mean): a dropped vertex read
    as reliable. A partial map's unmatched vertices already got 0 (corrkit.confidence)."""
    import subprocess
    import sys

    src, tgt, n, n_small = _two_piece_target(tmp_path)
    out, conf = tmp_path / "m.txt", tmp_path / "c.txt"
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", src, tgt, "--out", out, "--keep-largest",
                        "--confidence", conf, "--refine", "nn", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from corrkit.mapio import read_p2p

    p2p, values = read_p2p(out), np.loadtxt(conf)
    assert len(values) == len(p2p) == n + n_small and (p2p[n:] == -1).all()
    assert (values[p2p < 0] == 0).all() and (values[p2p >= 0] > 0).all()


def test_confidence_in_file_order_marks_the_dropped_pieces_0(tmp_path):
    from corrkit.mapio import confidence_to_file_order

    _, tgt, n, n_small = _two_piece_target(tmp_path)
    shape = Shape.load(tgt, keep_largest_component=True)
    values = confidence_to_file_order(np.linspace(0.5, 1.0, n), shape)
    np.testing.assert_array_equal(values[:n], np.linspace(0.5, 1.0, n))
    assert (values[n:] == 0).all() and len(values) == n + n_small


def test_a_batch_landmark_beyond_the_mesh_is_quoted_as_the_1_based_file_holds_it(tmp_path):
    """Round 12 made ``corrkit match --landmarks-one-based`` quote an out-of-range landmark as the file
    holds it; ``corrkit batch --landmarks-one-based`` still quoted it minus one, as '0-based indices
    0..n-1', and told the user to check that the file is 0-based."""
    from corrkit.batch_tasks import PairJob, match_pair_unshared

    src, tgt, n, n_small = _two_piece_target(tmp_path)
    # read from a 1-based file holding "1 1", "6 1001": target 1001 is one past the target's 1000 vertices
    job = PairJob("one", "two", "fmap", {}, "nn", {}, 1, landmarks=np.array([[0, 0], [5, n + n_small]]),
                  landmarks_path=str(tmp_path / "one__two.txt"), landmarks_one_based=True)
    with pytest.raises(LandmarkError) as e:
        match_pair_unshared(str(src), str(tgt), job, 30, False, False)
    text = str(e.value)
    assert f"target vertex {n + n_small + 1}" in text and f"1-based indices 1..{n + n_small}" in text


def test_batch_ground_truth_error_leaves_out_unmatched_lines_as_corrkit_match_does(sphere_pair):
    """``corrkit batch`` averaged the errors of every ground-truth line: one unmatched target vertex of a
    partial map (its error NaN) made the pair's mean error NaN, where ``corrkit match`` prints the mean
    over the matched lines and says how many were left out (round 12)."""
    from corrkit.batch_tasks import PairJob, _metrics
    from corrkit.geodesics import all_pairs_geodesics
    from corrkit.mapio import p2p_to_file_order

    M, N = sphere_pair
    n = N.n_vertices
    p2p = np.roll(np.arange(n), 1)  # every target vertex matched one vertex off
    p2p[:10] = -1  # ... but the first ten, unmatched (a partial map)
    lines = np.arange(n)
    job = PairJob("a", "b", "fmap", {}, "nn", {}, 1, gt=(lines, lines))
    distances = {"distances": all_pairs_geodesics(M, use_cache=False)}
    notes: list[str] = []
    out = _metrics(p2p, p2p_to_file_order(p2p, M, N), M, N, job, (lines, lines), distances, notes)
    from corrkit.evaluation import geodesic_errors

    expected = geodesic_errors(p2p[10:], lines[10:], np.arange(n - 10), M, distances=distances["distances"])
    assert out["mean_error"] == pytest.approx(float(np.mean(expected)))
    assert out["median_error"] == pytest.approx(float(np.median(expected)))
    assert any("10 of the 162 ground-truth target vertices have no match" in note for note in notes)


def test_per_step_errors_leave_out_the_dropped_target_piece_as_the_final_error_does(tmp_path):
    """``corrkit match --keep-largest --gt … --export``: the final error left the dropped piece's lines out
    (0.4164 in this case) but the exported per-step metrics measured them at the nearest kept vertex
    (0.3878 for the same final map). The app's two-.vts ground truth and batch's per-step rows did the same."""
    import csv
    import re
    import subprocess
    import sys

    src, tgt, n, n_small = _two_piece_target(tmp_path)
    gt = tmp_path / "gt.txt"  # the big tori are vertex for vertex the same; the small one matches the start
    np.savetxt(gt, np.r_[np.arange(n), np.arange(n_small)], fmt="%d")
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", src, tgt, "--out", tmp_path / "m.txt",
                        "--keep-largest", "--gt", gt, "--export", tmp_path / "exp", "--refine", "zoomout",
                        "--set", "k_max=40"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    printed = float(re.search(r"mean geodesic error ([0-9.]+)", r.stdout).group(1))
    rows = list(csv.DictReader(open(next((tmp_path / "exp").glob("*_metrics.csv")))))
    assert float(rows[-1]["mean_error"]) == pytest.approx(printed, abs=1e-4)

    from corrkit_app.files import read_ground_truth

    source, target = Shape.load(src, keep_largest_component=True), Shape.load(tgt, keep_largest_component=True)
    vs, vt = tmp_path / "s.vts", tmp_path / "t.vts"
    np.savetxt(vs, np.r_[np.arange(n), np.arange(n_small)] + 1, fmt="%d")
    np.savetxt(vt, np.arange(n + n_small) + 1, fmt="%d")
    assert read_ground_truth([vs, vt], source, target).n_rows == n

    from corrkit.batch_tasks import PairJob, _StepMetrics

    lines = (np.r_[np.arange(n), np.arange(n_small)], np.arange(n + n_small))
    job = PairJob("one", "two", "fmap", {}, "nn", {}, 1, gt=lines)
    gt_clean = (source.file_to_clean[lines[0]], target.file_to_clean[lines[1]])
    assert len(_StepMetrics(source, target, gt_clean, job).evaluator.gt_target) == n


def test_a_1_based_landmark_file_given_with_the_pair_is_not_told_to_use_a_cli_option(tmp_path, sphere_pair):
    """app13 made File > Load landmarks offer to read a 1-based file so, but a 1-based file given with the
    pair (``corrkit-app A B --landmarks FILE``, a drop of meshes and landmarks) still failed the load with
    'read it with --landmarks-one-based', an option corrkit-app does not have."""
    from corrkit_app.files import read_landmark_files

    M, N = sphere_pair
    path = tmp_path / "one_based.txt"
    path.write_text(f"1 1\n5 9\n{M.n_vertices} {N.n_vertices}\n")
    with pytest.raises(LandmarkError) as e:
        read_landmark_files([path], M, N)
    text = str(e.value)
    assert "looks 1-based" in text and "--landmarks-one-based" not in text and "Load landmarks" in text
    assert len(read_landmark_files([path], M, N, one_based=True)[0]) == 3
