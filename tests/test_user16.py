"""Findings of round 16's walk through partial scans, point-cloud files and batch as a new user
(docs/studies/user16.md), outside the app; each test fails without its fix."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from meshes import write_off


def _cli(*args):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_corrkit_match_says_how_many_target_vertices_a_partial_source_left_unmatched(cut_pair, tmp_path):
    # FAUST_r 010 cut to 70 % onto 011: the map file had 1527 of 4999 lines -1, and the only line about
    # it was "wrote map.txt (4999 lines, 0-based)": nothing said the pair was matched as partial.
    from corrkit.mapio import read_p2p

    full, part, _, _, lm = cut_pair
    write_off(tmp_path / "part.off", part.vertices, part.faces)
    write_off(tmp_path / "full.off", full.vertices, full.faces)
    np.savetxt(tmp_path / "lm.txt", lm[:, ::-1], fmt="%d")
    out = tmp_path / "map.txt"
    r = _cli("match", tmp_path / "part.off", tmp_path / "full.off", "--landmarks", tmp_path / "lm.txt",
             "--refine", "zoomout", "--set", "k_max=30", "--out", out, "--threads", "1")
    assert r.returncode == 0, r.stderr
    unmatched = int((read_p2p(out) < 0).sum())
    assert unmatched > 0.2 * full.n_vertices
    line = next(ln for ln in r.stderr.splitlines() if f"wrote {out}" in ln)
    assert f"{unmatched} of them" in line and "no counterpart" in line
    # the closing line names the pair as typed, source first ("matched full -> part" read reversed)
    assert "corrkit: matched part and full (a part vertex for each full vertex)" in r.stdout + r.stderr


def test_an_xyz_file_with_a_line_of_column_names_reads_as_its_points(tmp_path):
    # "x y z" or "X,Y,Z,Nx,Ny,Nz" on the first line, as spreadsheets and scanner software write them,
    # was refused: "line 1 is not a row of numbers: 'x y z'. A point-cloud text file holds 'x y z' ...".
    from meshes import fibonacci_sphere

    from corrkit.shape import Shape

    P = fibonacci_sphere(300)
    rows = "\n".join(" ".join(f"{x:.9f}" for x in r) for r in np.hstack([P, P]))  # unit normals: the points
    (tmp_path / "header.xyz").write_text("x y z\n" + "\n".join(ln.rsplit(" ", 3)[0] for ln in rows.splitlines()))
    (tmp_path / "header6.xyz").write_text("X,Y,Z,Nx,Ny,Nz\n" + rows.replace(" ", ","))
    plain = Shape.load(tmp_path / "header.xyz")
    assert plain.n_vertices == 300
    np.testing.assert_allclose(plain.vertices, P, atol=1e-8)
    with_normals = Shape.load(tmp_path / "header6.xyz")
    np.testing.assert_allclose(with_normals.vertices, P, atol=1e-8)
    np.testing.assert_allclose(with_normals.normals, P, atol=1e-6)  # columns 4-6 read as the normals


def test_a_word_in_a_later_line_of_an_xyz_file_is_still_refused(tmp_path):
    import pytest

    from corrkit.errors import ShapeError
    from corrkit.shape import Shape

    (tmp_path / "words.xyz").write_text("x y z\n0 0 0\nthe end of it\n1 0 0\n")
    with pytest.raises(ShapeError, match="line 3 is not a row of numbers"):
        Shape.load(tmp_path / "words.xyz")


def test_corrkit_batch_takes_the_point_clouds_of_a_folder(tmp_path):
    # A folder of full_011.off, cut_010.ply, cloud_012.xyz and tr_reg_013.off gave 3 pairs: the .xyz was
    # skipped without a word, and a list file naming it was refused ("is not a mesh file").
    import shutil

    from corrkit.batch import match_collection
    from corrkit.batch_plan import read_collection
    from corrkit.mapio import read_p2p
    from corrkit.meshio import read_mesh_file
    from corrkit.samples import sample_pair

    paths = sample_pair()
    coll = tmp_path / "coll"
    coll.mkdir()
    shutil.copy(paths["source"], coll / "strip_source.off")
    V = np.asarray(read_mesh_file(paths["target"]).vertices, float)
    np.savetxt(coll / "strip_cloud.xyz", V, fmt="%.9f")
    (tmp_path / "list.txt").write_text("coll/strip_source.off\ncoll/strip_cloud.xyz\n")
    assert read_collection(coll).names == ["strip_cloud", "strip_source"]
    assert read_collection(tmp_path / "list.txt").names == ["strip_cloud", "strip_source"]
    summary = match_collection(coll, tmp_path / "out", [("strip_source", "strip_cloud")],
                               refine_params={"k_max": 30, "k_step": 10}, scheduler="local", progress=False,
                               use_cache=False)
    row = summary["pairs"][0]
    assert row["status"] == "done", row
    assert len(read_p2p(tmp_path / "out" / "strip_source__strip_cloud.txt")) == len(V)


def test_a_partial_mesh_against_a_cloud_is_told_which_side_to_name_and_where(cut_pair):
    # FAUST_r 010 cut to 70 % against 011's vertex cloud: "... so the pair is matched as complete; for a
    # partial scan, set partial=source or partial=target (--set init.partial=...)". The message knows which
    # shape is the smaller one, and an app user has no --set.
    import pytest

    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality
    from corrkit.shape import Shape

    full, part, _, _, _ = cut_pair
    cloud = Shape(full.vertices, None, "cloud")
    with pytest.warns(ShapeWarning) as seen:
        assert detect_partiality(part, cloud) is None
    text = str(seen[0].message)
    assert "set partial=source (corrkit match --set init.partial=source;" in text
    assert "in the app, the initial map's partial field" in text
    with pytest.warns(ShapeWarning, match="set partial=target"):
        detect_partiality(cloud, part)


def test_corrkit_batch_counts_the_unmatched_lines_of_each_map(cut_pair, tmp_path):
    # corrkit batch on cut_010 and full_011 wrote a map with 2142 of 4999 lines -1, and summary.csv had no
    # column that said so (coverage is of the source).
    import csv

    from corrkit.batch import match_collection
    from corrkit.mapio import read_p2p

    full, part, _, _, _ = cut_pair
    coll = tmp_path / "coll"
    coll.mkdir()
    write_off(coll / "part.off", part.vertices, part.faces)
    write_off(coll / "full.off", full.vertices, full.faces)
    summary = match_collection(coll, tmp_path / "out", [("part", "full")], refine_params={"k_max": 30, "k_step": 10},
                               scheduler="local", progress=False, use_cache=False)
    unmatched = int((read_p2p(tmp_path / "out" / "part__full.txt") < 0).sum())
    assert unmatched > 0.1 * full.n_vertices
    assert summary["pairs"][0]["metrics"]["unmatched"] == unmatched
    with open(tmp_path / "out" / "summary.csv") as fh:
        assert int(next(csv.DictReader(fh))["unmatched"]) == unmatched


def test_landmark_coordinates_stay_finite_where_a_cloud_point_has_no_path(cut_pair):
    # cut_020 (70 % of FAUST_r 020) against 021's vertex cloud with partial=source: the agreement-weighted
    # Laplacian of the cloud leaves 6 of 5,000 points without a path (geodesic distance inf), the landmark
    # coordinates became NaN, and corrkit match failed with "the initial functional map (fmap) has rank 1".
    from corrkit.evaluation import geodesic_solver
    from corrkit.partial_init import landmark_coordinates
    from corrkit.shape import Shape

    full, part, _, _, lm = cut_pair
    cloud = Shape(full.vertices, None, "cloud")
    X_P = geodesic_solver(part).distances(lm[:, 1]).T
    X_F = geodesic_solver(full).distances(lm[:, 0]).T
    cut_off = X_F.copy()
    cut_off[5] = np.inf
    C_P, C_F = landmark_coordinates(part, cloud, X_P, cut_off, lm[:, 1], lm[:, 0])
    assert np.isfinite(C_P).all() and np.isfinite(C_F).all()
    np.testing.assert_allclose(C_F[5], np.delete(X_F, 5, axis=0).max(axis=0))  # as far as the farthest reachable
    np.testing.assert_array_equal(np.delete(C_F, 5, axis=0), np.delete(X_F, 5, axis=0))
    np.testing.assert_allclose(C_P, landmark_coordinates(part, cloud, X_P, X_F, lm[:, 1], lm[:, 0])[0])


def test_the_unmatched_note_never_says_zero_percent():
    # 3 lines of 4999 are -1: ".0%" wrote "(0%)", which reads as none
    from corrkit.cli_match import _unmatched_note

    p2p = np.zeros(4999, dtype=int)
    p2p[:3] = -1
    assert "3 of them (under 1%) -1" in _unmatched_note(p2p)
    p2p[:1527] = -1
    assert "1527 of them (31%) -1" in _unmatched_note(p2p)
    assert _unmatched_note(np.zeros(5, dtype=int)) == ""


def test_a_pts_file_with_a_count_and_then_a_line_of_column_names_reads_as_its_points(tmp_path):
    # "300" then "x y z" was refused: the column names were only looked for before a count
    import pytest
    from meshes import fibonacci_sphere

    from corrkit.errors import ShapeError
    from corrkit.shape import Shape

    P = fibonacci_sphere(300)
    rows = "\n".join(" ".join(f"{x:.9f}" for x in r) for r in P)
    (tmp_path / "count_header.pts").write_text("300\nx y z\n" + rows + "\n")
    np.testing.assert_allclose(Shape.load(tmp_path / "count_header.pts").vertices, P, atol=1e-8)
    (tmp_path / "short.pts").write_text("301\nx y z\n" + rows + "\n")
    with pytest.raises(ShapeError, match="declares 301 points but 300 follow"):
        Shape.load(tmp_path / "short.pts")
