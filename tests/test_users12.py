"""Defects found by the round-12 new-user pass (docs/studies/users12.md), one test each."""

import os
import subprocess
import sys

import numpy as np
import pytest

from corrkit.mapio import read_p2p
from corrkit.samples import sample_pair

FAST = ["--refine", "nn", "--quiet"]


def run(*args, env=None):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", **(env or {})}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def _error(stdout: str) -> float:
    return float(stdout.split("mean geodesic error")[1].split()[0])


@pytest.fixture(scope="module")
def sample():
    return sample_pair()


def test_ground_truth_lines_without_counterpart_are_left_out_of_the_error(tmp_path, sample):
    """A -1 line of a --gt map (no counterpart) was evaluated as the source's last vertex."""
    gt = read_p2p(sample["gt"])
    holed = gt.copy()
    holed[: len(gt) // 2] = -1
    holed_path = tmp_path / "gt_holed.txt"
    np.savetxt(holed_path, holed, fmt="%d")
    full = run("match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], "--gt", sample["gt"],
               "--out", tmp_path / "a.txt", *FAST)
    part = run("match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], "--gt", holed_path,
               "--out", tmp_path / "b.txt", "--export", tmp_path / "exp", *FAST)
    assert full.returncode == 0 and part.returncode == 0, part.stderr
    p2p = read_p2p(tmp_path / "b.txt")
    keep = holed >= 0
    assert f"exact matches {100 * np.mean(p2p[keep] == gt[keep]):.1f}%" in part.stdout
    # the kept half of a good map: the error stays of the full map's order, not inflated by -1 lines
    assert _error(part.stdout) < 3 * _error(full.stdout) + 0.01
    csv = next((tmp_path / "exp").glob("*_metrics.csv")).read_text().splitlines()
    last = float(csv[-1].split(",")[-1])
    assert last == pytest.approx(_error(part.stdout), rel=0.15)  # heat-method rows vs the cached matrix


def test_error_of_a_partial_source_map_is_a_number(tmp_path, sample):
    """A partial source leaves -1 in the map; the printed error was NaN (the mean over every line)."""
    from meshes import write_off

    from corrkit.derive import cut_by_plane
    from corrkit.meshio import read_mesh_file

    raw = read_mesh_file(sample["source"])
    V, F, kept = cut_by_plane(raw.vertices, raw.triangles, 0.6, direction=np.array([1.0, 0.0, 0.0]))
    kept = np.flatnonzero(kept) if kept.dtype == bool else np.asarray(kept)
    part = tmp_path / "part.off"
    write_off(part, V, F)
    new_index = -np.ones(len(raw.vertices), np.int64)
    new_index[kept] = np.arange(len(kept))
    gt = read_p2p(sample["gt"])
    gt_part = np.where(gt >= 0, new_index[gt], -1)  # target vertices over the cut-off part: no counterpart
    gt_path = tmp_path / "gt_part.txt"
    np.savetxt(gt_path, gt_part, fmt="%d")
    r = run("match", part, sample["target"], "--set", "init.partial=source", "--gt", gt_path,
            "--out", tmp_path / "m.txt", "--refine", "zoomout", "--set", "k_max=30", "--quiet")
    assert r.returncode == 0, r.stderr
    assert np.isfinite(_error(r.stdout)), r.stdout


def test_session_keeps_min_component_so_corrkit_export_keeps_the_map(tmp_path, sample):
    """A session written with --min-component 0 was re-exported with the default 0.1: the pieces the
    run had matched came back as -1 (the map changed between match --export and corrkit export)."""
    from meshes import write_off

    from corrkit.meshio import read_mesh_file

    raw = read_mesh_file(sample["target"])
    V, F = raw.vertices, raw.triangles
    scale = np.ptp(V, axis=0).max()
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]) * 0.02 * scale + V.max(axis=0) + 0.5 * scale
    target = tmp_path / "target_debris.off"
    tet_faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]) + len(V)
    write_off(target, np.vstack([V, tet]), np.vstack([F, tet_faces]))
    session, out = tmp_path / "s.json", tmp_path / "m.txt"
    r = run("match", sample["source"], target, "--landmarks", sample["landmarks"], "--min-component", "0",
            "--out", out, "--session", session, *FAST)
    assert r.returncode == 0, r.stderr
    matched = read_p2p(out)
    assert (matched[-4:] >= 0).all()  # the piece was kept and matched
    r = run("export", session, tmp_path / "again", "--only", "maps")
    assert r.returncode == 0, r.stderr
    again = read_p2p(next((tmp_path / "again").glob("*_target_to_source.txt")))
    np.testing.assert_array_equal(again, matched)


def test_landmark_messages_speak_the_files_index_base():
    """A 0 in a file read as 1-based was reported as 'a negative index. Indices are 0-based'; an index out
    of range in a 1-based file was quoted minus one; a negative index pointed to --one-based (the output
    option) instead of --landmarks-one-based."""
    from corrkit.errors import LandmarkError
    from corrkit.landmarks import check_landmarks, parse_landmarks

    with pytest.raises(LandmarkError) as e:
        parse_landmarks("0 0\n", one_based=True)
    assert "index 0" in str(e.value) and "1-based" in str(e.value) and "negative" not in str(e.value)
    with pytest.raises(LandmarkError) as e:
        parse_landmarks("-3 5\n")
    assert "--landmarks-one-based" in str(e.value) and " --one-based" not in str(e.value)
    pairs = parse_landmarks("1 1\n1200 5\n", one_based=True)
    with pytest.raises(LandmarkError) as e:
        check_landmarks(pairs, 1157, 1634, one_based=True)
    assert "vertex 1200" in str(e.value) and "1..1157" in str(e.value)
    with pytest.raises(LandmarkError) as e:  # a 1-based file read as 0-based: the top index is the count
        check_landmarks(parse_landmarks("1 1\n1157 5\n"), 1157, 1634)
    assert "--landmarks-one-based" in str(e.value)


@pytest.mark.parametrize("face, shown",
                         [("f 1 2 4", "vertex 4,"), ("f 1 2 5/1/1", "vertex 5,"), ("f -1 -2 -5", "vertex -5,")])
def test_obj_face_out_of_range_is_quoted_as_the_file_writes_it(tmp_path, face, shown):
    """OBJ is 1-based, but a bad face index was reported 0-based ('vertex 3 ... valid 0 to 2' for 'f 1 2 4')."""
    from corrkit.errors import ShapeError
    from corrkit.shape import Shape

    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + face + "\n")
    with pytest.raises(ShapeError) as e:
        Shape.load(path)
    assert shown in str(e.value) and "from 1 to 3" in str(e.value), str(e.value)


def test_match_takes_the_source_and_target_vts_files_as_ground_truth(tmp_path, sample):
    """docs/app.md passes '--gt SRC.vts TGT.vts' to corrkit-app; corrkit match refused the second file."""
    gt = read_p2p(sample["gt"])
    s_vts, t_vts = tmp_path / "s.vts", tmp_path / "t.vts"
    rows = np.arange(0, len(gt), 2)
    np.savetxt(s_vts, gt[rows] + 1, fmt="%d")  # FAUST layout: 1-based, line k of both files is one point
    np.savetxt(t_vts, rows + 1, fmt="%d")
    subset = -np.ones(len(gt), np.int64)
    subset[rows] = gt[rows]
    np.savetxt(tmp_path / "subset.txt", subset, fmt="%d")
    common = ["match", sample["source"], sample["target"], "--landmarks", sample["landmarks"], *FAST]
    by_map = run(*common, "--gt", tmp_path / "subset.txt", "--out", tmp_path / "a.txt")
    by_vts = run(*common, "--gt", s_vts, t_vts, "--out", tmp_path / "b.txt")
    assert by_map.returncode == 0 and by_vts.returncode == 0, by_vts.stderr
    assert "mean geodesic error" in by_vts.stdout
    assert by_vts.stdout.splitlines()[-1] == by_map.stdout.splitlines()[-1]
    swapped = run(*common, "--gt", t_vts, s_vts, "--out", tmp_path / "c.txt")
    assert swapped.returncode == 2 and "the source's .vts first" in swapped.stderr, swapped.stderr


@pytest.mark.parametrize("args", [("match", "a.off", "b.off", "--threads", "0"),
                                  ("bench", "--limit", "0"), ("bench", "--limit", "-1"), ("bench", "--jobs", "0")])
def test_counts_below_one_are_refused_before_any_work(args):
    """--limit 0 ran every pair and --limit -1 every pair but the last (a Python slice); --threads 0 and
    --jobs 0 were silently one."""
    r = run(*args)
    assert r.returncode == 2 and "must be at least 1" in r.stderr, r.stderr


def test_batch_ground_truth_maps_may_hold_lines_without_counterpart(tmp_path, sample):
    """corrkit batch --gt-dir refused a map with -1 lines ('refers to source vertex 1156 but the source
    mesh has 1157 vertices') and reported no error for the pair."""
    import json
    import shutil

    col, gt_dir = tmp_path / "col", tmp_path / "gt"
    col.mkdir()
    gt_dir.mkdir()
    for key in ("source", "target"):
        shutil.copy(sample[key], col)
    gt = read_p2p(sample["gt"])
    gt[::3] = -1
    np.savetxt(gt_dir / "strip_source__strip_target.txt", gt, fmt="%d")
    (tmp_path / "pairs.txt").write_text("strip_source strip_target\n")
    r = run("batch", col, "--pairs", tmp_path / "pairs.txt", "--gt-dir", gt_dir, "--refine", "nn",
            "--scheduler", "local", "--out", tmp_path / "maps", "--quiet")
    assert r.returncode == 0, r.stderr
    pair = json.loads((tmp_path / "maps" / "summary.json").read_text())["pairs"][0]
    assert not pair["warnings"], pair["warnings"]
    assert np.isfinite(pair["metrics"]["mean_error"])


def test_an_empty_landmark_file_is_said_not_silently_ignored(tmp_path, sample):
    """A landmark file with only comments matched without landmarks and said nothing."""
    empty = tmp_path / "lm.txt"
    empty.write_text("# no pairs yet\n")
    r = run("match", sample["source"], sample["target"], "--landmarks", empty, "--out", tmp_path / "m.txt", *FAST)
    assert r.returncode == 0 and "holds no landmark pairs" in r.stderr, r.stderr


def test_an_empty_pcd_file_gets_corrkits_one_line_only(tmp_path):
    """An empty .pcd went to Open3D, which printed its own colour-coded warning before corrkit's message."""
    path = tmp_path / "cloud.pcd"
    path.write_bytes(b"")
    code = f"from corrkit.pointio import read_point_cloud_file as r; r({str(path)!r})"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "file is empty" in r.stderr and "Open3D" not in r.stderr + r.stdout, r.stderr
    bad = tmp_path / "truncated.pcd"
    bad.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\n"
                   "HEIGHT 1\nPOINTS 10\nDATA binary\n" + "x" * 12)
    r = run("match", bad, bad, "--out", tmp_path / "m.txt", "--quiet")
    assert r.returncode == 2 and "Open3D WARNING" not in r.stderr + r.stdout, r.stderr
