"""The bad-input corpus (tests/corpus/make_corpus.py) through ``corrkit match``.

Every error case exits with status 2 and prints one line naming the file, the problem and the fix,
with no traceback; every case that must work exits 0 and its map is checked against the known
correspondence (for the orientation cases: the true map, not its mirror image).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import SOURCE, TARGET, build, load_cases  # noqa: E402

from corrkit.cli import main  # noqa: E402
from corrkit.errors import ShapeError  # noqa: E402
from corrkit.shape import Shape  # noqa: E402

# Small settings: the corpus shapes have 642 vertices.
FAST = ["--set", "k_max=30", "--set", "k_step=5", "--set", "init.descriptor_k=50", "--quiet"]


with tempfile.TemporaryDirectory(prefix="corrkit-corpus-ids-") as _ids_dir:
    _CASES = build(_ids_dir)  # the ids of the parametrisation (collected before any fixture); deleted at once


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """The corpus files, written once for this module into pytest's temporary folder."""
    folder = tmp_path_factory.mktemp("corpus")
    build(folder)
    meta, cases = load_cases(folder)
    return folder, meta, {(c.name, c.args): c for c in cases}


def _ids(kind):
    return [(c.name, c.args) for c in _CASES if c.kind == kind]


def _run_cli(argv, capsys, cache):
    os.environ["CORRKIT_CACHE_DIR"] = str(cache)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err, [str(w.message) for w in caught]


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


MESH_ERRORS = _ids("mesh-error")
MESH_OK = _ids("mesh-ok")
LANDMARK_ERRORS = _ids("landmark-error")
LANDMARK_OK = _ids("landmark-ok")
GT_ERRORS = _ids("gt-error")
SESSION_ERRORS = _ids("session-error")
AUTOSAVE_ERRORS = _ids("autosave-error")
PARAM_ERRORS = _ids("param-error")


def test_corpus_covers_the_issue_list():
    names = {n for n, _ in MESH_ERRORS + MESH_OK + LANDMARK_ERRORS + LANDMARK_OK + GT_ERRORS + SESSION_ERRORS
             + AUTOSAVE_ERRORS + PARAM_ERRORS}
    for must in ["ply_nan_list_count.ply", "ply_count_nan.ply", "ply_no_format.ply", "ply_big_endian.ply",
                 "fifo.off", "zero_link.ply", "oversized.off", "lm_zero_link.txt", "lm_fifo.txt", "lm_too_many.txt",
                 "gt_base_word.txt", "gt_huge_integer.txt", "gt_fractional.npy", "session_version_string.json",
                 "session_source_string.json", "session_null.json", "session_deep.json", "session_huge_int.json",
                 "session_float_index.json", "session_landmark_3_columns.json", "autosave_view_list.json",
                 "autosave_landmark_inf.json", "target_millimetres.off", "target_kilometres.off", "target_moved.off",
                 "set_w_desc_nan", "set_w_lap_inf", "set_all_weights_zero"]:
        assert must in names, must
    for must in ["empty.off", "truncated.off", "random.ply", "mesh.xyz", "off_bad_counts.off", "point_cloud.ply",
                 "quads_ngons.obj", "nan.off", "inf.obj", "duplicate_vertices.off", "isolated_vertices.off",
                 "zero_area_faces.off", "non_manifold_edge.off", "two_components.off", "single_triangle.off",
                 "inverted_orientation.off", "inconsistent_orientation.off", "lm_out_of_range.txt",
                 "lm_duplicate_source.txt", "lm_three_columns.txt", "lm_non_numeric.txt"]:
        assert must in names


def _env(case, monkeypatch):
    for key, value in case.extra.get("env", {}).items():
        monkeypatch.setenv(key, value)


@pytest.mark.parametrize("name, args", MESH_ERRORS, ids=[n for n, _ in MESH_ERRORS])
def test_bad_mesh_gives_one_line_with_file_problem_and_fix(corpus, capsys, tmp_path, monkeypatch, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    _env(case, monkeypatch)
    path = out / name
    with pytest.raises(ShapeError) as info:
        Shape.load(path)
    assert info.value.fix, "every mesh error says what to do"
    # as the target, and as the source
    for argv in (["match", out / SOURCE, path], ["match", path, out / TARGET]):
        code, _, err, _ = _run_cli([*argv, *case.args, *FAST], capsys, tmp_path)
        line = _one_line(err)
        assert code == 2
        assert line.startswith("corrkit: error: ") and name in line
        for fragment in case.expect:
            assert fragment in line
        assert info.value.fix in line


@pytest.mark.parametrize("name, args", PARAM_ERRORS, ids=[n for n, _ in PARAM_ERRORS])
def test_parameters_that_would_make_a_degenerate_map_are_refused(corpus, capsys, tmp_path, name, args):
    """Refused before any work, one line naming the parameter with its valid range; the previous map stays."""
    out, meta, cases = corpus
    case = cases[(name, args)]
    mapfile = tmp_path / "map.txt"
    mapfile.write_text("previous\n")
    refine = ["--refine", "ifm"] if any(a.startswith("sinkhorn") for a in case.args) else []
    code, _, err, _ = _run_cli(["match", out / SOURCE, out / TARGET, "--out", mapfile, *refine, *case.args, *FAST],
                               capsys, tmp_path)
    line = _one_line(err)
    assert code == 2 and line.startswith("corrkit: error: "), line
    for fragment in case.expect:
        assert fragment in line
    assert mapfile.read_text() == "previous\n"


@pytest.mark.parametrize("name, args", LANDMARK_ERRORS, ids=[n for n, _ in LANDMARK_ERRORS])
def test_bad_landmarks_give_one_line(corpus, capsys, tmp_path, monkeypatch, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    _env(case, monkeypatch)
    code, _, err, _ = _run_cli(["match", out / SOURCE, out / TARGET, "--landmarks", out / name, *case.args, *FAST],
                               capsys, tmp_path)
    line = _one_line(err)
    assert code == 2 and name in line
    for fragment in case.expect:
        assert fragment in line
    assert line.rstrip().endswith(".") and line.count(". ") >= 1  # a problem sentence, then the fix


def _check_map(mapfile: Path, out: Path, case, meta, tol_edges: float = 1.5) -> tuple[float, float]:
    """Fraction of checked target vertices matched within ``tol_edges`` mean edges of the truth / of its mirror."""
    p2p = np.loadtxt(mapfile, dtype=np.int64, comments="#")
    gt = np.asarray(case.gt)
    assert len(p2p) == len(gt)  # one line per target file vertex, whatever cleaning dropped
    src = Shape.load(out / SOURCE)
    V = src.vertices[src.file_to_clean]
    h = src.mean_edge_length
    mirror = np.asarray(meta["mirror"])
    sel = gt >= 0
    d = np.linalg.norm(V[p2p[sel]] - V[gt[sel]], axis=1)
    dm = np.linalg.norm(V[p2p[sel]] - V[mirror[gt[sel]]], axis=1)
    return float(np.mean(d < tol_edges * h)), float(np.mean(dm < tol_edges * h))


@pytest.mark.parametrize("name, args", MESH_OK, ids=[f"{n}{'+' + '+'.join(a) if a else ''}" for n, a in MESH_OK])
def test_cases_that_must_work_give_the_right_map(corpus, capsys, tmp_path, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    mapfile = tmp_path / "map.txt"
    code, stdout, err, caught = _run_cli(["match", out / SOURCE, out / name, "--out", mapfile, *case.args, *FAST],
                                         capsys, tmp_path)
    assert code == 0, err
    assert "Traceback" not in err
    if case.warn:
        assert any(case.warn in w for w in caught), caught
    if not case.extra.get("check_map", True):
        assert mapfile.exists()
        return
    good, mirrored = _check_map(mapfile, out, case, meta)
    assert good > 0.9, (good, mirrored)
    if case.extra.get("mirror_check"):
        assert mirrored < 0.3


@pytest.mark.parametrize("name, args", LANDMARK_OK, ids=[n for n, _ in LANDMARK_OK])
def test_landmark_files_that_must_work(corpus, capsys, tmp_path, monkeypatch, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    _env(case, monkeypatch)
    mapfile = tmp_path / "map.txt"
    code, stdout, err, _ = _run_cli(["match", out / SOURCE, out / TARGET, "--landmarks", out / name, "--out",
                                     mapfile, *case.args, *FAST], capsys, tmp_path)
    assert code == 0, err
    case.gt = meta["perm"]
    good, _ = _check_map(mapfile, out, case, meta)
    assert good > 0.9


def test_orientation_matters_for_this_shape(corpus):
    """Without the loader's re-orientation the inverted copy gives the mirror map: the test has teeth."""
    from corrkit.pipeline import run_match

    out, meta, cases = corpus
    src, tgt = Shape.load(out / SOURCE), Shape.load(out / TARGET)
    perm, mirror = np.asarray(meta["perm"]), np.asarray(meta["mirror"])
    flipped = Shape(tgt.vertices, tgt.faces[:, ::-1])  # bypasses the loader
    params = {"k_max": 30, "k_step": 5}
    res = run_match(src, flipped, None, "fmap", {"descriptor_k": 50}, "zoomout", params)
    p2p = src.clean_to_file[res.p2p][tgt.file_to_clean]
    assert np.mean(p2p == mirror[perm]) > 0.5 > np.mean(p2p == perm)


def _subprocess(*args, cache):
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_real_process_prints_one_line_and_a_traceback_only_with_debug(corpus, tmp_path):
    out, _, _ = corpus
    r = _subprocess("match", out / SOURCE, out / "off_face_index_out_of_range.off", "--quiet", cache=tmp_path)
    assert r.returncode == 2, r.stderr
    line = _one_line(r.stderr)
    assert "off_face_index_out_of_range.off" in line and "refers to vertex" in line
    r = _subprocess("match", out / SOURCE, out / "off_face_index_out_of_range.off", "--quiet", "--debug",
                    cache=tmp_path)
    assert r.returncode != 0 and "Traceback" in r.stderr and "ShapeError" in r.stderr


def test_real_process_warns_in_one_line_and_works(corpus, tmp_path):
    out, _, _ = corpus
    r = _subprocess("match", out / SOURCE, out / "inverted_orientation.off", "--quiet", "--out", tmp_path / "m.txt",
                    *FAST[:-1], cache=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("corrkit: warning: ") and "inverted_orientation.off" in lines[0]


# --------------------------------------------------------------------------------------------------
# Ground truth, sessions and autosaves read back (issue 11)


@pytest.mark.parametrize("name, args", GT_ERRORS, ids=[n for n, _ in GT_ERRORS])
def test_bad_ground_truth_gives_one_line_before_matching(corpus, capsys, tmp_path, monkeypatch, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    _env(case, monkeypatch)
    mapfile = tmp_path / "map.txt"
    code, _, err, _ = _run_cli(["match", out / SOURCE, out / TARGET, "--gt", out / name, "--out", mapfile, *FAST],
                               capsys, tmp_path)
    line = _one_line(err)
    assert code == 2 and line.startswith("corrkit: error: ") and name in line, line
    for fragment in case.expect:
        assert fragment in line, line
    assert not mapfile.exists()


def test_ground_truth_with_an_index_base_header_is_read(corpus, capsys, tmp_path):
    out, meta, _ = corpus
    perm = np.asarray(meta["perm"])
    gt = tmp_path / "gt.txt"
    gt.write_text("# index-base: 1\n" + "".join(f"{int(x) + 1}\n" for x in perm))
    code, stdout, err, _ = _run_cli(["match", out / SOURCE, out / TARGET, "--gt", gt, *FAST], capsys, tmp_path)
    assert code == 0, err
    assert "exact matches" in stdout


@pytest.mark.parametrize("name, args", SESSION_ERRORS, ids=[n for n, _ in SESSION_ERRORS])
def test_damaged_session_gives_one_line(corpus, capsys, tmp_path, name, args):
    out, meta, cases = corpus
    case = cases[(name, args)]
    code, _, err, _ = _run_cli(["export", out / name, tmp_path / "exports"], capsys, tmp_path)
    line = _one_line(err)
    assert code == 2 and line.startswith("corrkit: error: ") and name in line, line
    for fragment in case.expect:
        assert fragment in line, line
    assert not (tmp_path / "exports").exists() or not list((tmp_path / "exports").iterdir())


def test_the_good_session_of_the_corpus_exports(corpus, capsys, tmp_path):
    out, meta, _ = corpus
    code, stdout, err, _ = _run_cli(["export", out / "session_good.json", tmp_path / "exports", "--only", "maps"],
                                    capsys, tmp_path)
    assert code == 0, err
    p2p = np.loadtxt(tmp_path / "exports" / "source--target_target_to_source.txt", dtype=np.int64)
    np.testing.assert_array_equal(p2p, meta["perm"])


@pytest.mark.parametrize("name, args", AUTOSAVE_ERRORS, ids=[n for n, _ in AUTOSAVE_ERRORS])
def test_damaged_autosave_is_kept_aside_and_named(corpus, tmp_path, name, args):
    from corrkit_app import autosave

    out, meta, cases = corpus
    case = cases[(name, args)]
    path = tmp_path / name
    shutil.copyfile(out / name, path)
    with pytest.raises(autosave.AutosaveDamaged) as info:
        autosave.read_autosave(path)
    message = str(info.value)
    assert name in message and "starting without it" in message
    for fragment in case.expect:
        assert fragment in message, message
    assert not path.exists() and info.value.kept.read_bytes() == (out / name).read_bytes()
    assert autosave.read_autosave(path) is None  # the next start is a fresh one


def test_the_good_autosave_of_the_corpus_reads(corpus):
    from corrkit_app import autosave

    out, _, _ = corpus
    data = autosave.read_autosave(out / "autosave_good.json")
    assert data["landmarks"][0]["name"] == "a"
