"""corrkit batch without a cluster: collections, pair plans, records, atomic writes, refused outputs."""

import json
import os

import numpy as np
import pytest
from meshes import grid, write_off

from corrkit.batch_output import (
    RECORD_FORMAT,
    RECORD_VERSION,
    check_not_inputs,
    finished_row,
    prepare_out_dir,
    record_path,
    remove_stale_temps,
    write_atomic,
    write_text_atomic,
)
from corrkit.batch_plan import BatchError, plan_pairs, read_collection
from corrkit.cli import main
from corrkit.datasets import DatasetError
from corrkit.session import file_sha256


@pytest.fixture
def folder(tmp_path):
    V, F = grid(4, 4)
    for name in ("b_02", "a_01", "c_03"):
        write_off(tmp_path / f"{name}.off", V, F)
    (tmp_path / "notes.txt").write_text("not a mesh\n")
    return tmp_path


def test_collection_from_folder_glob_and_list(folder, tmp_path):
    assert read_collection(folder).names == ["a_01", "b_02", "c_03"]
    assert read_collection(str(folder / "[ab]_*.off")).names == ["a_01", "b_02"]
    sub = tmp_path / "lists"
    sub.mkdir()
    listing = sub / "shapes.txt"
    listing.write_text(f"# my shapes\n../c_03.off\n\n{folder / 'a_01.off'}  # absolute\n")
    coll = read_collection(listing)
    assert coll.names == ["a_01", "c_03"]
    assert coll.shapes["c_03"].path.resolve() == (folder / "c_03.off").resolve()
    assert coll.list_file == listing


def test_collection_errors(folder, tmp_path):
    with pytest.raises(BatchError, match="not found"):
        read_collection(tmp_path / "missing")
    with pytest.raises(BatchError, match="single mesh"):
        read_collection(folder / "a_01.off")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BatchError, match="no meshes"):
        read_collection(tmp_path / "empty")
    other = tmp_path / "other"
    other.mkdir()
    V, F = grid(3, 3)
    write_off(other / "a_01.off", V, F)
    listing = tmp_path / "dupes.txt"
    listing.write_text(f"{folder / 'a_01.off'}\n{other / 'a_01.off'}\n")
    with pytest.raises(BatchError, match="both named 'a_01'"):
        read_collection(listing)
    bad = tmp_path / "bad.txt"
    bad.write_text("scan.e57\n")  # a scanner format corrkit does not read (.xyz is read since round 16)
    with pytest.raises(BatchError, match="line 1"):
        read_collection(bad)


def test_pair_plans(folder, tmp_path):
    coll = read_collection(folder)
    assert plan_pairs(coll, "all") == [("a_01", "b_02"), ("a_01", "c_03"), ("b_02", "c_03")]
    # the template is the target of every pair: one map line per template vertex
    assert plan_pairs(coll, None, template="b_02") == [("a_01", "b_02"), ("c_03", "b_02")]
    assert plan_pairs(coll, None, template="3") == [("a_01", "c_03"), ("b_02", "c_03")]
    listing = tmp_path / "pairs.txt"
    listing.write_text("c_03 a_01\n2, 1  # by number\nc_03.off a_01\n")
    assert plan_pairs(coll, listing) == [("c_03", "a_01"), ("b_02", "a_01")]  # duplicates removed, order kept
    assert plan_pairs(coll, [("a_01", "c_03")]) == [("a_01", "c_03")]
    listing.write_text("c_03 zz\n")
    with pytest.raises(DatasetError, match="line 1.*zz"):
        plan_pairs(coll, listing)
    with pytest.raises(BatchError, match="no pairs"):
        plan_pairs(coll, None)


def test_write_atomic_keeps_the_old_file_and_no_temp_on_failure(tmp_path):
    target = tmp_path / "map.txt"
    target.write_text("previous\n")

    def failing(tmp):
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, failing)
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.txt"]
    write_text_atomic(target, "new\n")
    assert target.read_text() == "new\n"
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())  # not mkstemp's private 0600


def _umask():
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_prepare_out_dir_checks_and_cleans(tmp_path):
    out = prepare_out_dir(tmp_path / "a" / "b")
    assert (out / "records").is_dir()
    (out / ".x__y.txt.corrkit-tmp-999999999-0123abcd.txt").write_text("left by a killed run")
    (out / "records" / ".x__y.json.corrkit-tmp-999999999-0123abcd.json").write_text("")
    (out / ".x__y.export.tmp").mkdir()
    assert remove_stale_temps(out) == 3
    (tmp_path / "file").write_text("")
    with pytest.raises(BatchError, match="is a file"):
        prepare_out_dir(tmp_path / "file")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(BatchError, match="cannot write"):
            prepare_out_dir(ro)


def test_inputs_are_never_outputs_even_through_symlinks(tmp_path):
    real = tmp_path / "lm"
    real.mkdir()
    (real / "a__b.txt").write_text("0 0\n")
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(BatchError, match="overwrite its input"):
        check_not_inputs([link / "a__b.txt"], [real / "./a__b.txt"])
    check_not_inputs([tmp_path / "out" / "a__b.txt"], [real / "a__b.txt"])


def test_finished_row_needs_matching_key_and_map_hash(tmp_path):
    out = prepare_out_dir(tmp_path)
    (out / "a__b.txt").write_text("# index-base: 0\n1\n2\n")
    record = {"format": RECORD_FORMAT, "version": RECORD_VERSION, "key": "k1",
              "map_sha256": file_sha256(out / "a__b.txt"), "row": {"source": "a", "target": "b"}}
    record_path(out, "a__b").write_text(json.dumps(record))
    assert finished_row(out, "a__b", "k1") == {"source": "a", "target": "b"}
    assert finished_row(out, "a__b", "k2") is None  # other settings
    (out / "a__b.txt").write_text("# index-base: 0\n1\n")  # truncated map
    assert finished_row(out, "a__b", "k1") is None
    for broken in ("", "{", "null", "[]", json.dumps({**record, "row": 3})):
        record_path(out, "a__b").write_text(broken)
        assert finished_row(out, "a__b", "k1") is None
    (out / "a__b.txt").unlink()
    assert finished_row(out, "a__b", "k1") is None


def test_cli_refuses_before_any_work(folder, tmp_path, capsys):
    assert main(["batch", str(folder), "--all-pairs", "--out", str(folder / "a_01.off")]) == 2
    assert "output folder is a file" in capsys.readouterr().err
    lm = tmp_path / "lm"
    lm.mkdir()
    assert main(["batch", str(folder), "--all-pairs", "--out", str(lm), "--landmarks-dir", str(lm)]) == 2
    assert "--landmarks-dir folder" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "nope"), "--all-pairs", "--out", str(tmp_path / "o")]) == 2
    assert "collection not found" in capsys.readouterr().err
    assert main(["batch", str(folder), "--all-pairs", "--out", str(tmp_path / "o"), "--set", "bogus=1"]) == 2
    assert "unknown parameter 'bogus'" in capsys.readouterr().err
    assert main(["batch", str(folder), "--all-pairs", "--out", str(tmp_path / "o"), "--set", "k_max=-3"]) == 2
    assert main(["batch", str(folder), "--all-pairs", "--out", ""]) == 2
    assert "empty path" in capsys.readouterr().err
    fifo = tmp_path / "pairs.fifo"
    os.mkfifo(fifo)  # would block a reader forever
    assert main(["batch", str(folder), "--pairs", str(fifo), "--out", str(tmp_path / "o")]) == 2
    assert "not a regular file" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # one of --pairs / --all-pairs / --to-template is required
        main(["batch", str(folder), "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o" / "summary.json").exists()


def test_pair_task_runs_in_process_and_equals_run_match(tmp_path):
    """The worker-side functions alone (no cluster): the map is run_match's, the basis is shared."""
    from corrkit.batch_tasks import PairJob, match_pair, prepare_shape
    from corrkit.mapio import p2p_to_file_order
    from corrkit.pipeline import run_match
    from corrkit.samples import sample_pair
    from corrkit.shape import Shape

    paths = sample_pair()
    params = {"k_max": 40, "k_step": 2}
    src = prepare_shape(str(paths["source"]), False, 100, False, 1)
    tgt = prepare_shape(str(paths["target"]), False, 100, False, 1)
    job = PairJob("strip_source", "strip_target", "fmap", {}, "zoomout", params, 1)
    outcome = match_pair(src, tgt, job)
    assert outcome.shared_basis and outcome.worker
    assert set(outcome.metrics) == {"coverage", "bijectivity", "smoothness", "unmatched"}
    s, t = Shape.load(paths["source"]), Shape.load(paths["target"])
    expected = p2p_to_file_order(run_match(s, t, refine_params=params, threads=1).p2p, s, t)
    np.testing.assert_array_equal(outcome.p2p_file, expected)
    # a refiner asking for more eigenpairs than were shared computes them on its own copy
    big = match_pair(src, tgt, PairJob("strip_source", "strip_target", "fmap", {}, "zoomout",
                                       {"k_max": 120, "k_step": 40}, 1))
    assert not big.shared_basis and len(src.shape.eigenbasis(100)[0]) == 100
    assert any("larger eigenbasis" in w for w in big.warnings)
