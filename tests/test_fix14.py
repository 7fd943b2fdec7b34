"""Round 14 fixes (docs/studies/fix14.md): defects that rounds 12-13's reviews noticed and left (core, CLI, batch)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from meshes import icosphere

from corrkit.errors import MapError
from corrkit.shape import Shape


@pytest.fixture(scope="module")
def uneven_pair():
    """Two spheres of different vertex counts (162 and 642), so swapped .vts files fit the other way round."""
    V, F = icosphere(2)
    W, G = icosphere(3)
    return Shape(V, F, "small"), Shape(W, G, "big")


def _vts(path, rows_0_based) -> str:
    np.savetxt(path, np.asarray(rows_0_based) + 1, fmt="%d")
    return str(path)


def _three_messages(paths, source, target) -> list[str]:
    """The message of the CLI's, the app's and batch's ground-truth readers for the same files."""
    from corrkit.batch_tasks import PairJob, _ground_truth
    from corrkit.cli_match import _read_ground_truth
    from corrkit_app.files import read_ground_truth

    texts = []
    for read in (lambda: _read_ground_truth(argparse.Namespace(gt=paths, gt_one_based=False), source, target),
                 lambda: read_ground_truth(paths, source, target)):
        with pytest.raises(MapError) as e:
            read()
        texts.append(e.value.problem)
    from corrkit.ground_truth import pair_vts_rows, read_vts_rows

    rows = pair_vts_rows(read_vts_rows(paths[0]), read_vts_rows(paths[1]), *paths)
    gt, problem = _ground_truth(PairJob("s", "t", "fmap", {}, "nn", {}, 1, gt=rows, gt_paths=tuple(paths)),
                                source, target)
    assert gt is None and problem
    texts.append(problem)
    return texts


def test_the_three_ground_truth_readers_say_the_same_about_swapped_vts_files(tmp_path, uneven_pair):
    """``corrkit match``, the app and ``corrkit batch`` each read two .vts files with their own messages; batch
    said 'ground truth refers to source vertex …' with no hint that the files were given the other way round."""
    small, big = uneven_pair
    lines = np.arange(150)
    s_vts, t_vts = _vts(tmp_path / "small.vts", lines), _vts(tmp_path / "big.vts", lines + 300)
    texts = _three_messages([t_vts, s_vts], small, big)  # the target's file first
    assert texts[0] == texts[1] and texts[0] in texts[2], texts
    assert "cannot belong to the loaded source mesh" in texts[0] and "line 1 names vertex 300" in texts[0]
    assert "other way round" in texts[2]


def test_one_vts_file_alone_gets_the_same_hint_in_corrkit_match_as_in_the_app(tmp_path, uneven_pair):
    """The app said 'a .vts file alone is not ground truth'; ``corrkit match --gt ONE.vts`` said the file has the
    wrong number of entries for a map."""
    from corrkit.cli_match import _read_ground_truth

    small, big = uneven_pair
    with pytest.raises(MapError) as e:
        _read_ground_truth(argparse.Namespace(gt=[_vts(tmp_path / "a.vts", np.arange(100))], gt_one_based=False),
                           small, big)
    assert "a .vts file alone is not ground truth" in str(e.value)


def test_the_shared_reader_returns_0_based_file_rows_of_both_kinds(tmp_path, uneven_pair):
    """Two .vts files (1-based) and one map file (0-based, -1 lines left out) give the same rows."""
    from corrkit.ground_truth import read_ground_truth

    small, big = uneven_pair
    target_rows = np.arange(0, big.n_file_vertices, 3)
    source_rows = target_rows % small.n_file_vertices
    gs, gt = read_ground_truth([_vts(tmp_path / "s.vts", source_rows), _vts(tmp_path / "t.vts", target_rows)],
                               small, big)
    np.testing.assert_array_equal(gs, source_rows)
    np.testing.assert_array_equal(gt, target_rows)
    dense = -np.ones(big.n_file_vertices, np.int64)
    dense[target_rows] = source_rows
    np.savetxt(tmp_path / "map.txt", dense, fmt="%d")
    gs2, gt2 = read_ground_truth([tmp_path / "map.txt"], small, big)
    np.testing.assert_array_equal(gs2, source_rows)
    np.testing.assert_array_equal(gt2, target_rows)
    with pytest.raises(MapError, match="has 10 lines but the source's s.vts has"):
        read_ground_truth([tmp_path / "s.vts", _vts(tmp_path / "short.vts", np.arange(10))], small, big)


def _two_piece(folder):
    """A torus (800 vertices) beside a small torus (200 vertices); the small one goes with --min-component 0.5."""
    from app_fixtures import _write_off, torus

    V, F = torus()
    v2, f2 = torus(20, 10, R=0.3, r=0.1)
    path = folder / "two.off"
    _write_off(path, np.vstack([V, v2 + [4.0, 0.0, 0.0]]), np.vstack([F, f2 + len(V)]))
    return path, len(V), len(v2)


def _match(*args):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_lines_whose_source_vertex_is_dropped_are_left_out_and_exact_matches_use_the_same_lines(tmp_path):
    """With ``--min-component``, a ground-truth line whose source vertex is in a dropped piece was measured at the
    nearest kept vertex (an error the map could never avoid), and 'exact matches' counted the lines whose target
    vertex has no match (the mean left those out): both now use the measured lines only, and the line says how
    many were left out."""
    import re

    from corrkit.evaluation import geodesic_errors
    from corrkit.mapio import p2p_from_file_order, read_p2p

    mesh, n, n_small = _two_piece(tmp_path)
    gt = np.r_[np.arange(n), np.arange(n_small)]  # the small target piece (dropped) names big-piece vertices
    gt[:50] = n + np.arange(50)  # 50 kept target vertices whose true source is on the dropped small piece
    np.savetxt(tmp_path / "gt.txt", gt, fmt="%d")
    out = _match(mesh, mesh, "--min-component", "0.5", "--gt", tmp_path / "gt.txt", "--out", tmp_path / "m.txt",
                 "--refine", "nn", "--quiet")
    p2p = read_p2p(tmp_path / "m.txt")
    assert (p2p[n:] == -1).all() and (p2p[:n] >= 0).all()
    measured = np.arange(50, n)  # not the dropped target piece, not the lines into the dropped source piece
    line = out.splitlines()[-1]
    assert f"exact matches {100 * np.mean(p2p[measured] == gt[measured]):.1f}%" in line, line
    assert f"{n_small} of the {n + n_small} ground-truth target vertices have no match" in line
    assert f"50 of the {n + n_small} ground-truth lines have their source vertex in a dropped piece" in line
    src = Shape.load(mesh, min_component=0.5)
    err = geodesic_errors(p2p_from_file_order(p2p, src, src), src.file_to_clean[gt[measured]],
                          src.file_to_clean[measured], src)
    assert float(re.search(r"mean geodesic error ([0-9.]+)", line).group(1)) == pytest.approx(np.mean(err), abs=2e-4)


def test_kept_ground_truth_leaves_out_lines_into_a_dropped_source_piece(tmp_path):
    """The per-step errors (``--export``), batch's and the app's rows measured such lines at the nearest kept
    vertex too (``corrkit.metrics.kept_ground_truth`` only dropped the target side)."""
    from corrkit.metrics import kept_ground_truth
    from corrkit_app.files import read_ground_truth

    mesh, n, n_small = _two_piece(tmp_path)
    shape = Shape.load(mesh, min_component=0.5)
    gs, gt = n + np.arange(n_small), np.arange(n_small)  # every line's source vertex is on the dropped piece
    assert len(kept_ground_truth(np.r_[gs, 7], np.r_[gt, 7], shape, shape)[0]) == 1
    s_vts, t_vts = _vts(tmp_path / "s.vts", np.r_[gs, 7]), _vts(tmp_path / "t.vts", np.r_[gt, 7])
    assert read_ground_truth([s_vts, t_vts], shape, shape).n_rows == 1


def test_batch_leaves_out_lines_into_a_dropped_source_piece_as_corrkit_match_does(tmp_path):
    """``corrkit batch`` (``--keep-largest``) measured such lines at the nearest kept vertex too, and its
    ``exact_matches`` counted every line."""
    from corrkit.batch_tasks import PairJob, _ground_truth, _metrics
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import all_pairs_geodesics
    from corrkit.mapio import p2p_to_file_order

    mesh, n, n_small = _two_piece(tmp_path)
    shape = Shape.load(mesh, min_component=0.5)
    gt = np.r_[np.arange(n), np.arange(n_small)]
    gt[:50] = n + np.arange(50)
    lines = np.arange(n + n_small)
    job = PairJob("a", "a", "fmap", {}, "nn", {}, 1, gt=(gt, lines), gt_paths=(str(tmp_path / "gt.txt"),))
    gt_clean, problem = _ground_truth(job, shape, shape)
    assert problem is None
    p2p = np.roll(np.arange(n), 3)  # every kept target vertex matched three vertices off
    p2p[100:110] = np.arange(100, 110)  # ... but ten, matched exactly
    distances = {"distances": all_pairs_geodesics(shape, use_cache=False)}
    notes: list[str] = []
    p2p_file = p2p_to_file_order(p2p, shape, shape)
    out = _metrics(p2p, p2p_file, shape, shape, job, gt_clean, distances, notes)
    measured = np.arange(50, n)
    expected = geodesic_errors(p2p, gt[measured], measured, distances=distances["distances"], area=shape.area)
    assert out["mean_error"] == pytest.approx(float(np.mean(expected)))
    assert out["exact_matches"] == pytest.approx(10 / len(measured))
    assert any(f"50 of the {n + n_small} ground-truth lines have their source vertex in a dropped piece" in note
               for note in notes), notes


def test_a_session_keeps_two_vts_ground_truth_files_and_still_reads_version_1(tmp_path, mesh_pair):
    """``corrkit match --gt SRC.vts TGT.vts --session`` recorded no ground truth (the schema held one path)."""
    import json

    from corrkit.export import bundle_from_session, read_session

    vs, vt = mesh_pair.vts
    _match(mesh_pair.source, mesh_pair.target, "--gt", vs, vt, "--session", tmp_path / "s.json", "--refine", "nn",
           "--quiet")
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["version"] == 2
    session = read_session(tmp_path / "s.json")
    assert session.ground_truth == (vs.resolve(), vt.resolve())
    assert bundle_from_session(session).ground_truth == session.ground_truth
    # a version-1 session (one map file) still opens with its ground truth
    from corrkit.session import file_sha256

    data["version"] = 1
    data["ground_truth"] = {"path": str(mesh_pair.gt), "sha256": file_sha256(mesh_pair.gt)}
    (tmp_path / "v1.json").write_text(json.dumps(data))
    assert read_session(tmp_path / "v1.json").ground_truth == (mesh_pair.gt,)
    # a session without two .vts files is written as version 1, which corrkit before round 14 reads
    _match(mesh_pair.source, mesh_pair.target, "--gt", mesh_pair.gt, "--session", tmp_path / "one.json", "--refine",
           "nn", "--quiet")
    one = json.loads((tmp_path / "one.json").read_text())
    assert one["version"] == 1 and set(one["ground_truth"]) == {"path", "sha256"}
    assert read_session(tmp_path / "one.json").ground_truth == (mesh_pair.gt.resolve(),)
    _match(mesh_pair.source, mesh_pair.target, "--session", tmp_path / "none.json", "--refine", "nn", "--quiet")
    assert json.loads((tmp_path / "none.json").read_text())["version"] == 1
    # one of the two files changed: neither is loaded, and a note says so
    changed = tmp_path / "t.vts"
    changed.write_text(vt.read_text() + "1\n")
    data["version"] = 2
    data["ground_truth"] = {"files": [{"path": str(vs), "sha256": file_sha256(vs)},
                                      {"path": str(changed), "sha256": file_sha256(vt)}]}
    (tmp_path / "changed.json").write_text(json.dumps(data))
    session = read_session(tmp_path / "changed.json")
    assert session.ground_truth == () and "changed since the session was saved" in session.notes[0]


def _collection(folder):
    """A folder of two meshes: the two-piece torus twice (the small piece goes with --min-component 0.5)."""
    import shutil

    col = folder / "col"
    col.mkdir()
    mesh, n, n_small = _two_piece(folder)
    shutil.copy(mesh, col / "a.off")
    shutil.copy(mesh, col / "b.off")
    return col, n, n_small


def test_batch_refuses_threads_per_worker_0_before_making_the_output_folder(tmp_path):
    """``corrkit batch --threads-per-worker 0`` was refused only after the output folder was made."""
    from corrkit.batch import BatchError, match_collection

    col, _, _ = _collection(tmp_path)
    with pytest.raises(BatchError, match="at least 1"):
        match_collection(col, tmp_path / "out", threads_per_worker=0, scheduler="local", progress=False)
    assert not (tmp_path / "out").exists()


def test_batch_takes_min_component_as_match_does_and_records_it(tmp_path):
    """``corrkit batch`` had no ``--min-component`` (``match`` has one) and its exported sessions recorded None."""
    import json
    import subprocess
    import sys

    from corrkit.cli import build_parser
    from corrkit.export import read_session
    from corrkit.mapio import read_p2p

    helps = []
    for command in ("match", "batch"):
        sub = next(a for a in build_parser()._subparsers._group_actions[0].choices.values()
                   if a.prog.endswith(command))
        helps.append(next(a.help for a in sub._actions if "--min-component" in a.option_strings))
    assert helps[0] == helps[1]
    col, n, n_small = _collection(tmp_path)
    (tmp_path / "pairs.txt").write_text("a b\n")
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "batch", str(col), "--pairs", str(tmp_path / "pairs.txt"),
                        "--min-component", "0.5", "--refine", "nn", "--scheduler", "local", "--export", "--quiet",
                        "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    p2p = read_p2p(tmp_path / "out" / "a__b.txt")
    assert (p2p[n:] == -1).all() and (p2p[:n] >= 0).all()  # the small piece was dropped
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["settings"]["min_component"] == 0.5
    session = read_session(next((tmp_path / "out" / "a__b").glob("*_session.json")))
    assert session.min_component == 0.5
