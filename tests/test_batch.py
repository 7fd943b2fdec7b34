"""corrkit batch on real Dask clusters: maps equal ``corrkit match``'s, a killed worker, resume, a corrupt
mesh, and a scheduler and two workers started as separate processes.

The collection is the bundled sample plus generated copies with exact ground truth: the source strip moved
rigidly and the source strip with its vertices permuted (``corres/NAME.vts``, as in FAUST_r).
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from meshes import permuted_copy, write_off

from corrkit.batch import match_collection
from corrkit.cli import main
from corrkit.meshio import read_mesh_file
from corrkit.samples import sample_pair

pytest.importorskip("distributed")

FAST = {"k_max": 40, "k_step": 2}
FAST_ARGS = ["--set", "k_max=40", "--set", "k_step=2"]
PAIRS = [("moved", "permuted"), ("moved", "strip_source"), ("moved", "strip_target"), ("permuted", "strip_source"),
         ("permuted", "strip_target"), ("strip_source", "strip_target")]


def make_collection(folder: Path) -> Path:
    """The sample pair, a rigid motion and a vertex permutation of its source, with exact ground truth."""
    paths = sample_pair()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "corres").mkdir(exist_ok=True)
    shutil.copy(paths["source"], folder / "strip_source.off")
    shutil.copy(paths["target"], folder / "strip_target.off")
    raw = read_mesh_file(paths["source"])
    V, F = np.asarray(raw.vertices, float), np.asarray(raw.triangles, np.int64)
    n = len(V)
    Q, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))  # a rotation, not a reflection
    write_off(folder / "moved.off", V @ Q.T + [0.3, -1.0, 2.0], F)
    Vp, Fp, perm = permuted_copy(V, F, seed=5)
    write_off(folder / "permuted.off", Vp, Fp)
    # line k of every .vts is the source's vertex k (1-based, as FAUST_r)
    np.savetxt(folder / "corres" / "strip_source.vts", np.arange(1, n + 1), fmt="%d")
    np.savetxt(folder / "corres" / "moved.vts", np.arange(1, n + 1), fmt="%d")
    np.savetxt(folder / "corres" / "permuted.vts", np.argsort(perm) + 1, fmt="%d")
    return folder


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    return make_collection(tmp_path_factory.mktemp("batch") / "coll")


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c, \
            Client(c) as client:
        yield client


@pytest.fixture(scope="module")
def reference(collection, cluster, tmp_path_factory):
    """A full batch on the 2-worker LocalCluster, disk cache off: (out folder, summary)."""
    out = tmp_path_factory.mktemp("batch") / "reference"
    seen = []
    summary = match_collection(collection, out, refine_params=FAST, scheduler=cluster, use_cache=False,
                               threads_per_worker=1, progress=False, on_pair=seen.append)
    assert len(seen) == 6
    return out, summary


def _maps(folder: Path) -> dict[str, bytes]:
    return {f"{s}__{t}": (folder / f"{s}__{t}.txt").read_bytes() for s, t in PAIRS}


def test_maps_equal_corrkit_match_pair_by_pair(reference, collection, cluster, tmp_path, capsys):
    out, summary = reference
    assert summary["counts"] == {"pairs": 6, "done": 6, "skipped": 0, "failed": 0, "remaining": 0, "shapes": 4,
                                 "shapes_failed": 0}
    assert [(r["source"], r["target"]) for r in summary["pairs"]] == PAIRS
    for s, t in PAIRS:
        expected = tmp_path / f"{s}__{t}.txt"
        assert main(["match", str(collection / f"{s}.off"), str(collection / f"{t}.off"), *FAST_ARGS,
                     "--threads", "1", "--quiet", "--out", str(expected)]) == 0
        assert (out / f"{s}__{t}.txt").read_bytes() == expected.read_bytes(), f"{s} -> {t} differs"
    capsys.readouterr()
    workers = set(cluster.scheduler_info()["workers"])
    rows = {(r["source"], r["target"]): r for r in summary["pairs"]}
    for row in rows.values():
        assert row["worker"] in workers and row["shared_basis"] and row["message"] == ""
        assert row["timings"]["refinement"] > 0 and "eigenbasis" not in row["timings"]  # per-shape, not per-pair
    for shape in summary["shapes"]:
        assert shape["status"] == "done" and shape["basis_size"] == 100 and shape["timings"]["eigenbasis"] > 0
    assert {s["name"] for s in summary["shapes"] if "geodesics" in s["timings"]} == {"moved", "permuted"}
    # exact ground truth: the rigid copy and the permuted copy are the source itself
    for pair in (("moved", "permuted"), ("moved", "strip_source"), ("permuted", "strip_source")):
        m = rows[pair]["metrics"]
        assert m["exact_matches"] > 0.9 and m["mean_error"] < 0.01, (pair, m)
    for pair in (("moved", "strip_target"), ("strip_source", "strip_target")):
        assert "mean_error" not in rows[pair]["metrics"] and rows[pair]["metrics"]["coverage"] > 0.5
    csv_rows = (out / "summary.csv").read_text().splitlines()
    assert len(csv_rows) == 7 and csv_rows[0].startswith("source,target,status,map,worker")
    assert json.loads((out / "summary.json").read_text())["counts"]["done"] == 6


def test_shared_per_shape_work_and_recomputing_it_give_the_same_maps(reference, collection, cluster, tmp_path):
    summary = match_collection(collection, tmp_path, PAIRS[:2], refine_params=FAST, scheduler=cluster,
                               use_cache=False, threads_per_worker=1, share_shapes=False, progress=False)
    assert summary["counts"]["done"] == 2
    for s, t in PAIRS[:2]:
        assert (tmp_path / f"{s}__{t}.txt").read_bytes() == (reference[0] / f"{s}__{t}.txt").read_bytes()
    assert all(r["timings"]["eigenbasis"] > 0 for r in summary["pairs"])  # each pair solved its own


def test_rerun_computes_only_the_missing_pairs(reference, collection, cluster, tmp_path):
    run = dict(refine_params=FAST, scheduler=cluster, threads_per_worker=1, progress=False)
    first = match_collection(collection, tmp_path, PAIRS[:4], **run)
    assert first["counts"]["done"] == 4
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*__*.txt")}
    seen = []
    second = match_collection(collection, tmp_path, "all", on_pair=seen.append, **run)
    assert second["counts"] == {**second["counts"], "done": 2, "skipped": 4, "failed": 0}
    assert sorted((r["source"], r["target"]) for r in seen) == PAIRS[4:]
    assert all(p.stat().st_mtime_ns == m for p, m in stamps.items())  # finished maps untouched
    assert [r["status"] for r in second["pairs"]] == ["skipped"] * 4 + ["done"] * 2
    assert second["pairs"][0]["metrics"] == first["pairs"][0]["metrics"]  # skipped rows keep their results
    # a damaged map is recomputed; other settings recompute everything
    damaged = tmp_path / "moved__strip_source.txt"
    damaged.write_text(damaged.read_text()[:100])
    third = match_collection(collection, tmp_path, "all", **run)
    assert (third["counts"]["done"], third["counts"]["skipped"]) == (1, 5)
    assert damaged.read_bytes() == (reference[0] / damaged.name).read_bytes()
    assert _maps(tmp_path) == _maps(reference[0])
    fourth = match_collection(collection, tmp_path, PAIRS[:2], **{**run, "refine_params": {"k_max": 30}})
    assert fourth["counts"]["done"] == 2
    assert not list(tmp_path.glob(".*.tmp")) and not list((tmp_path / "records").glob(".*.tmp"))


def test_corrupt_mesh_fails_its_pairs_only_and_exits_non_zero(collection, cluster, tmp_path, capsys):
    coll = tmp_path / "coll"
    coll.mkdir()
    for name in ("strip_source", "strip_target", "moved"):
        shutil.copy(collection / f"{name}.off", coll)
    (coll / "broken.off").write_text("OFF\n3 1 0\n0 0 0\n1 0\n")
    out = tmp_path / "out"
    code = main(["batch", str(coll), "--all-pairs", "--out", str(out), "--scheduler", cluster.scheduler.address,
                 "--threads-per-worker", "1", "--quiet", *FAST_ARGS])
    captured = capsys.readouterr()
    assert code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["done"] == 3 and summary["counts"]["failed"] == 3
    assert {(f["source"], f["target"]) for f in summary["failures"]} == {
        ("broken", "moved"), ("broken", "strip_source"), ("broken", "strip_target")}
    for f in summary["failures"]:
        assert f["message"].startswith("shape broken failed:") and "broken.off" in f["message"]
        assert "\n" not in f["message"]
    assert [s["status"] for s in summary["shapes"] if s["name"] == "broken"] == ["failed"]
    assert "3 done" in captured.out and "3 failed" in captured.out
    assert "failed broken -> moved" in captured.err
    assert sorted(p.name for p in out.glob("*__*.txt")) == ["moved__strip_source.txt", "moved__strip_target.txt",
                                                            "strip_source__strip_target.txt"]


def _records(out: Path) -> list[Path]:
    """The finished pairs' records in ``out``; not an atomic write's temporary file
    (``.<name>.corrkit-tmp-<pid>-<token>.json``, which pathlib's ``*.json`` also matches: a signal
    sent when only that file existed interrupted the write, and no pair had finished)."""
    return [p for p in (out / "records").glob("*.json") if not p.name.startswith(".")]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_batch_keeps_finished_maps_and_resumes(collection, cluster, reference, tmp_path, signum):
    out = tmp_path / "out"
    command = ["batch", str(collection), "--all-pairs", "--out", str(out), "--scheduler", cluster.scheduler.address,
               "--threads-per-worker", "1", "--no-eval", "--quiet", *FAST_ARGS]
    proc = subprocess.Popen([sys.executable, "-m", "corrkit.cli", *command], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and not _records(out):
            time.sleep(0.05)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signum, err  # 130 after SIGINT, 143 after SIGTERM, as shells report
    assert "corrkit: interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    finished = summary["counts"]["done"]  # confirmed before the signal (a pair being written counts as remaining)
    assert summary["interrupted"] and summary["counts"]["remaining"] == 6 - finished >= 1
    for row in summary["pairs"]:
        if row["status"] == "done":
            assert (out / row["map"]).read_bytes() == (reference[0] / row["map"]).read_bytes()
    assert not list(out.glob(".*.tmp")) and not list((out / "records").glob(".*.tmp"))
    on_disk = len(_records(out))
    rerun = match_collection(collection, out, refine_params=FAST, scheduler=cluster, threads_per_worker=1,
                             evaluate=False, progress=False)
    # a record may land between the signal and the summary, so every pair can be on disk
    assert 1 <= rerun["counts"]["skipped"] == on_disk <= 6 and finished <= on_disk
    assert rerun["counts"]["done"] == 6 - on_disk
    assert _maps(out) == _maps(reference[0])


def test_landmarks_dir_template_mode_and_exports(collection, cluster, tmp_path, capsys):
    paths = sample_pair()
    lm = tmp_path / "lm"
    lm.mkdir()
    shutil.copy(paths["landmarks"], lm / "strip_source__strip_target.txt")
    out = tmp_path / "out"
    summary = match_collection(collection, out, template="strip_target", landmarks_dir=lm, refine_params=FAST,
                               scheduler=cluster, threads_per_worker=1, export=True, progress=False)
    pairs = {(r["source"], r["target"]): r for r in summary["pairs"]}
    assert set(pairs) == {("moved", "strip_target"), ("permuted", "strip_target"), ("strip_source", "strip_target")}
    assert pairs[("strip_source", "strip_target")]["status"] == "done"
    for other in ("moved", "permuted"):  # with --landmarks-dir every pair needs its file
        assert pairs[(other, "strip_target")]["status"] == "failed"
        assert "no landmark file" in pairs[(other, "strip_target")]["message"]
    expected = tmp_path / "expected.txt"
    assert main(["match", str(collection / "strip_source.off"), str(collection / "strip_target.off"), *FAST_ARGS,
                 "--landmarks", str(paths["landmarks"]), "--threads", "1", "--quiet", "--out", str(expected)]) == 0
    capsys.readouterr()
    assert (out / "strip_source__strip_target.txt").read_bytes() == expected.read_bytes()
    exported = {p.name for p in (out / "strip_source__strip_target").iterdir()}
    assert any(n.endswith(".ply") for n in exported) and any(n.endswith(".json") for n in exported)


def test_in_process_scheduler(collection, reference, tmp_path):
    summary = match_collection(collection, tmp_path, PAIRS[-1:], refine_params=FAST, scheduler="local",
                               threads_per_worker=1, use_cache=False, dashboard=False, progress=False)
    assert summary["counts"]["done"] == 1 and summary["scheduler"]["workers"] == 1
    name = "strip_source__strip_target.txt"
    assert (tmp_path / name).read_bytes() == (reference[0] / name).read_bytes()


def test_killing_a_worker_mid_run_still_completes_the_batch(collection, reference, tmp_path):
    """The default local cluster of processes; one worker is killed (SIGKILL) while it holds work."""
    from distributed import default_client

    killed = []

    def kill_a_busy_worker(row):
        if killed:
            return
        client = default_client()
        busy = [addr for addr, keys in client.processing().items() if keys]
        if busy:
            pids = client.run(os.getpid)
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])

    summary = match_collection(collection, tmp_path, refine_params=FAST, scheduler="processes", workers=2,
                               threads_per_worker=1, use_cache=False, evaluate=False, dashboard=False,
                               progress=False, on_pair=kill_a_busy_worker)
    assert killed, "no worker was busy after the first pair"
    assert summary["counts"]["done"] == 6 and summary["counts"]["failed"] == 0
    assert _maps(tmp_path) == _maps(reference[0])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """End a process this test started, and its children (its own session)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)


@pytest.mark.slow
def test_corrkit_batch_against_a_scheduler_and_two_workers_in_their_own_processes(collection, reference, tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs: list[subprocess.Popen] = []

    def start(name, *args):
        log = open(logs / f"{name}.log", "w")
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True))

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        for i in range(2):
            start(f"worker{i}", "worker", address, "--nthreads", "1", "--no-dashboard", "--name", f"w{i}")
        out = tmp_path / "out"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # both workers registered
            from distributed import Client

            try:
                with Client(address, timeout="5s") as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except (OSError, TimeoutError):
                time.sleep(1)
        command = ["batch", str(collection), "--all-pairs", "--out", str(out), "--scheduler", address,
                   "--threads-per-worker", "1", "--no-cache", "--no-eval", "--quiet", *FAST_ARGS]
        run = subprocess.run([sys.executable, "-m", "corrkit.cli", *command], capture_output=True, text=True,
                             timeout=300)
        assert run.returncode == 0, run.stderr + "".join(p.read_text() for p in logs.iterdir())
        assert "6 done" in run.stdout
        summary = json.loads((out / "summary.json").read_text())
        assert summary["scheduler"]["address"] == address and summary["scheduler"]["workers"] == 2
        assert len({r["worker"] for r in summary["pairs"]}) == 2  # both workers took pairs
        assert _maps(out) == _maps(reference[0])
    finally:
        for proc in reversed(procs):
            _stop(proc)
