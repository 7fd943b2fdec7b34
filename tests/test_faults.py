"""Faults around the outputs of corrkit (issue 11): signals, kill -9, full disk, file-size limits,
read-only folders, bad output paths, outputs that would overwrite an input, hostile parameters and
plugins. Real processes where the fault is a process's fate (signals, limits, kills); the
corpus pair of ``tests/corpus/make_corpus.py`` as the meshes.

Every output is checked before any work and written atomically in one transaction at the end
(``corrkit.atomicio``): after any of these faults the previous files are intact, byte for byte,
and no temporary file is left once the next run has looked at the folder.
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import SOURCE, TARGET, build  # noqa: E402

from corrkit import atomicio  # noqa: E402
from corrkit.cli import main  # noqa: E402
from corrkit.errors import CorrkitError  # noqa: E402

FAST = ["--set", "k_max=30", "--set", "k_step=5", "--set", "init.descriptor_k=50", "--quiet"]
PREVIOUS = "previous result\n"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("corpus")
    build(out)
    return out


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in Path(folder).iterdir() if atomicio.is_temp_name(p.name))


def _env(tmp_path, **extra):
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(tmp_path / "cache"), **extra}
    env.pop("CORRKIT_TEST_PAUSE", None)
    env.update(extra)
    return env


def _cli(*args, env, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout, **kw)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _previous_outputs(folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"--out": folder / "map.txt", "--fmap": folder / "C.npy", "--session": folder / "s.json"}
    for p in paths.values():
        p.write_text(PREVIOUS)
    return paths


def _assert_previous(paths: dict[str, Path]) -> None:
    for option, p in paths.items():
        assert p.read_text() == PREVIOUS, option
    assert _temps(next(iter(paths.values())).parent) == []


# --------------------------------------------------------------------------------------------------
# Output paths: checked before the work starts, one line naming the path, the problem and the fix


def _no_loading(monkeypatch):
    from corrkit.shape import Shape

    def refuse(*a, **k):
        raise AssertionError("the mesh was loaded before the output path was checked")

    monkeypatch.setattr(Shape, "load", refuse)


@pytest.mark.parametrize("option", ["--out", "--fmap", "--session", "--export"])
@pytest.mark.parametrize("case", ["missing folder", "folder as file", "parent is a file", "empty", "dev full"])
def test_bad_output_paths_fail_before_any_work(corpus, tmp_path, capsys, monkeypatch, option, case):
    _no_loading(monkeypatch)
    afile = tmp_path / "a_file.txt"
    afile.write_text("x")
    path = {"missing folder": tmp_path / "no" / "such" / "folder" / "out.txt",
            "folder as file": tmp_path, "parent is a file": afile / "out.txt", "empty": "",
            "dev full": "/dev/full"}[case]
    if option == "--export" and case == "folder as file":
        path = afile  # a folder is what --export wants; a file is the wrong kind
    if option == "--export" and case == "missing folder":
        pytest.skip("a missing export folder is created")
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), option, str(path), *FAST])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and line.startswith("corrkit: error: ")
    assert option in line or case == "empty" and "empty" in line
    if case != "empty":
        assert str(path) in line
    assert line.rstrip().endswith(".") and ". " in line  # a problem, then the fix
    expected = {"missing folder": "does not exist", "folder as file": "is a folder, not a file" if option != "--export"
                else "is a regular file, not a folder", "parent is a file": "is a regular file, not a folder",
                "empty": "empty string", "dev full": "is a character device"}[case]
    assert expected in line, line


def test_a_missing_export_folder_is_created(corpus, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    folder = tmp_path / "new" / "exports"
    assert main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--export", str(folder), *FAST]) == 0
    assert (folder / "source--target_target_to_source.txt").is_file() and _temps(folder) == []


def _as_nobody():
    """preexec_fn: drop root to 'nobody', so that folder permissions apply to the child."""
    import pwd

    nobody = pwd.getpwnam("nobody")
    os.setgid(nobody.pw_gid)
    os.setuid(nobody.pw_uid)


def test_read_only_folder_fails_before_any_work(corpus, tmp_path):
    shared = Path(tempfile.mkdtemp(prefix="corrkit-ro-"))
    try:
        src, tgt = shared / SOURCE, shared / TARGET
        shutil.copyfile(corpus / SOURCE, src)
        shutil.copyfile(corpus / TARGET, tgt)
        ro = shared / "read-only"
        ro.mkdir()
        (ro / "map.txt").write_text(PREVIOUS)
        os.chmod(ro, 0o555)
        os.chmod(shared, 0o777)
        for p in (src, tgt, ro / "map.txt"):
            os.chmod(p, 0o644)
        preexec = None
        if os.geteuid() == 0:
            try:
                import pwd

                pwd.getpwnam("nobody")
            except (ImportError, KeyError):
                pytest.skip("running as root without a 'nobody' user: permissions cannot be tested")
            preexec = _as_nobody
        env = _env(tmp_path, CORRKIT_CACHE_DIR=str(shared / "cache"), HOME=str(shared))
        try:
            r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", str(src), str(tgt), "--out",
                                str(ro / "map.txt"), *FAST], capture_output=True, text=True, env=env, timeout=300,
                               preexec_fn=preexec, cwd=shared)
        except PermissionError:
            pytest.skip("'nobody' cannot run this Python (see test_unwritable_folders_simulated)")
        if "ModuleNotFoundError" in r.stderr or "Permission denied: '/" in r.stderr and "corrkit:" not in r.stderr:
            pytest.skip(f"the unprivileged child cannot import corrkit here: {r.stderr[-200:]}")
        line = _one_line(r.stderr)
        assert r.returncode == 2, r.stderr
        assert "not writable (permission denied)" in line and "map.txt" in line, line
        assert "loaded" not in r.stderr
        assert (ro / "map.txt").read_text() == PREVIOUS
    finally:
        os.chmod(shared / "read-only", 0o755)
        shutil.rmtree(shared, ignore_errors=True)


@pytest.mark.parametrize("err, expected", [(13, "not writable (permission denied)"),
                                           (30, "read-only file system"), (28, "the disk is full")])
def test_unwritable_folders_simulated(corpus, tmp_path, capsys, monkeypatch, err, expected):
    """Permission denied, read-only file system, full disk: as the probe sees them (root bypasses chmod)."""
    _no_loading(monkeypatch)
    real_open = os.open

    def fake_open(path, flags, *args, **kwargs):
        if ".probe.corrkit-tmp-" in os.fspath(path):
            raise OSError(err, os.strerror(err), os.fspath(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake_open)
    code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--out", str(tmp_path / "m.txt"), *FAST])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and expected in line and "m.txt" in line, line


# --------------------------------------------------------------------------------------------------
# Full disk and file-size limits


def _limit(nbytes):
    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return apply


def test_file_size_limit_is_refused_before_the_work(corpus, tmp_path):
    folder = tmp_path / "outs"
    paths = _previous_outputs(folder)
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", corpus / SOURCE, corpus / TARGET,
                        "--out", paths["--out"], *FAST], capture_output=True, text=True, env=_env(tmp_path),
                       preexec_fn=_limit(1000), timeout=300)
    line = _one_line(r.stderr)
    assert r.returncode == 2 and "file-size limit (ulimit -f) is 1000 bytes" in line and "map.txt" in line, line
    _assert_previous(paths)


def test_file_size_limit_hit_while_writing_keeps_the_previous_file(tmp_path):
    """The limit hit during the write itself (the estimate said it fits): OutputError, old file intact."""
    target = tmp_path / "big.txt"
    target.write_text(PREVIOUS)
    code = textwrap.dedent(f"""
        from corrkit.atomicio import atomic_write, OutputError
        try:
            with atomic_write({str(target)!r}) as fh:
                for i in range(100000):
                    fh.write(f"{{i}}\\n")
        except OutputError as exc:
            print(exc)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, preexec_fn=_limit(20000),
                       timeout=120)
    assert "file-size limit" in r.stdout and "big.txt" in r.stdout, (r.stdout, r.stderr)
    assert target.read_text() == PREVIOUS and _temps(tmp_path) == []


def test_a_full_disk_keeps_the_previous_file(tmp_path, monkeypatch):
    """Writes that fail with ENOSPC (the temporary file replaced by /dev/full): the target is untouched."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    target = tmp_path / "map.txt"
    target.write_text(PREVIOUS)
    monkeypatch.setattr(atomicio._Pending, "open_fd", lambda self: os.open("/dev/full", os.O_WRONLY))
    with pytest.raises(atomicio.OutputError, match="the disk is full. Free some space"):
        atomicio.save_txt(target, np.arange(100000))
    assert target.read_text() == PREVIOUS and _temps(tmp_path) == []


def test_room_is_checked_against_free_space(tmp_path):
    st = os.statvfs(tmp_path)
    free = st.f_bavail * st.f_frsize
    with pytest.raises(atomicio.OutputError, match="are free on its disk"):
        atomicio.check_room({tmp_path / "x.txt": free + 10**12})
    atomicio.check_room({tmp_path / "x.txt": 10})


# --------------------------------------------------------------------------------------------------
# Signals and kills: nothing partial, the previous outputs intact


def _start_paused(corpus, tmp_path, folder, point, extra=()):
    paths = _previous_outputs(folder)
    env = _env(tmp_path, CORRKIT_TEST_PAUSE=f"{point}:120")
    proc = subprocess.Popen([sys.executable, "-m", "corrkit.cli", "match", str(corpus / SOURCE),
                             str(corpus / TARGET), "--out", str(paths["--out"]), "--fmap", str(paths["--fmap"]),
                             "--session", str(paths["--session"]), *FAST, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for(proc, f"corrkit: paused at {point}")
    return proc, paths


def _wait_for(proc, text, timeout=300):
    deadline = time.monotonic() + timeout
    seen = ""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 1.0)
        if ready:
            line = proc.stderr.readline()
            seen += line
            if text in line:
                return seen
            if not line and proc.poll() is not None:
                break
    proc.kill()
    raise AssertionError(f"never saw {text!r}: {seen}")


@pytest.mark.parametrize("sig, status, point", [
    (signal.SIGINT, 130, "after-write"),
    (signal.SIGTERM, 143, "after-write"),
    (signal.SIGINT, 130, "before-write"),
])
def test_a_signal_leaves_the_previous_outputs_intact(corpus, tmp_path, sig, status, point):
    folder = tmp_path / "outs"
    proc, paths = _start_paused(corpus, tmp_path, folder, point)
    if point == "after-write":  # the new outputs sit in temporary files, not yet renamed
        assert len(_temps(folder)) == 3
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert err.strip().splitlines()[-1].startswith("corrkit: interrupted"), err
    _assert_previous(paths)


def test_kill_9_while_writing_then_the_next_run_cleans_up(corpus, tmp_path):
    folder = tmp_path / "outs"
    proc, paths = _start_paused(corpus, tmp_path, folder, "after-write")
    stale = _temps(folder)
    assert len(stale) == 3
    proc.kill()  # SIGKILL: no handler runs
    proc.wait(timeout=60)
    for p in paths.values():
        assert p.read_text() == PREVIOUS
    assert _temps(folder) == stale  # left behind by the killed process
    r = _cli("match", corpus / SOURCE, corpus / TARGET, "--out", paths["--out"], *FAST, env=_env(tmp_path))
    assert r.returncode == 0, r.stderr
    assert _temps(folder) == []  # the next run removed them
    assert len(np.loadtxt(paths["--out"], dtype=np.int64)) == 642


def test_kill_9_in_the_middle_of_a_big_write(tmp_path):
    """A child writes a big map slowly through the atomic writer and is killed half way."""
    target = tmp_path / "map.txt"
    target.write_text(PREVIOUS)
    code = textwrap.dedent(f"""
        import sys, time
        from corrkit.atomicio import atomic_write
        with atomic_write({str(target)!r}) as fh:
            for i in range(6890):
                fh.write(f"{{i}}\\n")
                if i == 5000:
                    fh.flush()
                    print("half", flush=True)
                    time.sleep(120)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "half"
    proc.kill()
    proc.wait(timeout=60)
    assert target.read_text() == PREVIOUS  # never truncated
    (stale,) = _temps(tmp_path)
    assert (tmp_path / stale).read_text().count("\n") == 5001  # the partial data went to the temporary file
    atomicio.write_text(tmp_path / "other.txt", "next run\n")  # any later write into the folder
    assert _temps(tmp_path) == [] and target.read_text() == PREVIOUS


def test_export_interrupted_writes_nothing(corpus, tmp_path):
    session = tmp_path / "s.json"
    r = _cli("match", corpus / SOURCE, corpus / TARGET, "--session", session, *FAST, env=_env(tmp_path))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "exports"
    proc = subprocess.Popen([sys.executable, "-m", "corrkit.cli", "export", str(session), str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(tmp_path, CORRKIT_TEST_PAUSE="after-write:120"))
    _wait_for(proc, "corrkit: paused at after-write")
    assert len(_temps(out)) > 5
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "corrkit: interrupted" in err, err
    assert list(out.iterdir()) == []


def _tiny_dataset(corpus, folder: Path) -> Path:
    """The corpus pair as a two-shape dataset (meshes + corres/NAME.vts, 1-based)."""
    import json

    folder.mkdir()
    (folder / "corres").mkdir()
    perm = np.asarray(json.loads((corpus / "cases.json").read_text())["perm"])
    for name, rows in (("shape_000", perm), ("shape_001", np.arange(len(perm)))):
        shutil.copyfile(corpus / (SOURCE if name == "shape_000" else TARGET), folder / f"{name}.off")
        np.savetxt(folder / "corres" / f"{name}.vts", rows + 1, fmt="%d")
    (folder / "pairs.txt").write_text("shape_000 shape_001\nshape_001 shape_000\n" * 3)
    return folder


def test_bench_checks_its_outputs_first_and_a_signal_keeps_them(corpus, tmp_path):
    data = _tiny_dataset(corpus, tmp_path / "data")
    env = _env(tmp_path)
    r = _cli("bench", "--dataset", data, "--pairs", data / "pairs.txt", "--json", tmp_path / "no" / "r.json",
             env=env)
    line = _one_line(r.stderr)
    assert r.returncode == 2 and "--json" in line and "does not exist" in line, line
    out = tmp_path / "r.json"
    out.write_text(PREVIOUS)
    proc = subprocess.Popen([sys.executable, "-m", "corrkit.cli", "bench", "--dataset", str(data), "--pairs",
                             str(data / "pairs.txt"), "--methods", "zoomout:k_max=300", "--settings", "auto",
                             "--json", str(out), "--markdown", str(tmp_path / "r.md")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for(proc, "[1/6]")  # one pair done, the next one running
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    if proc.returncode == 0:
        pytest.skip("the benchmark finished before the signal (a fast machine)")
    assert proc.returncode == 130 and "corrkit: interrupted" in err, err
    assert out.read_text() == PREVIOUS and not (tmp_path / "r.md").exists() and _temps(tmp_path) == []


# --------------------------------------------------------------------------------------------------
# Outputs that would overwrite an input


@pytest.mark.parametrize("spelling", ["same", "dot", "symlink", "hardlink"])
@pytest.mark.parametrize("option, victim", [("--out", "source"), ("--fmap", "target"), ("--session", "landmarks"),
                                            ("--out", "gt")])
def test_an_output_naming_an_input_is_refused(corpus, tmp_path, capsys, monkeypatch, option, victim, spelling):
    import json

    _no_loading(monkeypatch)
    src, tgt = tmp_path / SOURCE, tmp_path / TARGET
    shutil.copyfile(corpus / SOURCE, src)
    shutil.copyfile(corpus / TARGET, tgt)
    perm = json.loads((corpus / "cases.json").read_text())["perm"]
    lm, gt = tmp_path / "lm.txt", tmp_path / "gt.txt"
    lm.write_text("0 1\n")
    gt.write_text("".join(f"{x}\n" for x in perm))
    files = {"source": src, "target": tgt, "landmarks": lm, "gt": gt}
    before = {k: p.read_bytes() for k, p in files.items()}
    victim_path = files[victim]
    monkeypatch.chdir(tmp_path)
    if spelling == "same":
        out = str(victim_path)
    elif spelling == "dot":
        out = f"./sub/../{victim_path.name}"
        (tmp_path / "sub").mkdir()
    elif spelling == "symlink":
        out = str(tmp_path / "link")
        os.symlink(victim_path, out)
    else:
        out = str(tmp_path / "hard")
        os.link(victim_path, out)
    code = main(["match", str(src), str(tgt), "--landmarks", str(lm), "--gt", str(gt), option, out, *FAST])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and f"{option} would overwrite the" in line and "same file" in line, line
    assert {k: p.read_bytes() for k, p in files.items()} == before


def test_export_folder_holding_an_input_with_an_export_name_is_refused(corpus, tmp_path, capsys, monkeypatch):
    """An earlier export used as the ground truth, and a new export into the same folder."""
    import json

    _no_loading(monkeypatch)
    src, tgt = tmp_path / "a.off", tmp_path / "b.off"
    shutil.copyfile(corpus / SOURCE, src)
    shutil.copyfile(corpus / TARGET, tgt)
    gt = tmp_path / "a--b_target_to_source.txt"
    gt.write_text("".join(f"{x}\n" for x in json.loads((corpus / "cases.json").read_text())["perm"]))
    code = main(["match", str(src), str(tgt), "--gt", str(gt), "--export", str(tmp_path), *FAST])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and "--export would overwrite the ground-truth file" in line, line


def test_writes_to_a_protected_input_are_refused_at_write_time(tmp_path):
    victim = tmp_path / "mesh.off"
    victim.write_text("OFF\n")
    with atomicio.protected_inputs({"source mesh": victim}):
        with pytest.raises(atomicio.OutputError, match="would overwrite the source mesh"):
            atomicio.write_text(tmp_path / "." / "mesh.off", "x")
    assert victim.read_text() == "OFF\n"


def test_a_transaction_renames_everything_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text(PREVIOUS)
    with pytest.raises(RuntimeError):
        with atomicio.output_transaction():
            atomicio.write_text(a, "new a")
            assert a.read_text() == PREVIOUS  # not renamed yet
            atomicio.write_text(b, "new b")
            raise RuntimeError("a failure after both writes")
    assert a.read_text() == PREVIOUS and not b.exists() and _temps(tmp_path) == []
    with atomicio.output_transaction():
        atomicio.write_text(a, "new a")
        atomicio.write_text(b, "new b")
    assert a.read_text() == "new a" and b.read_text() == "new b" and _temps(tmp_path) == []


def test_atomic_writes_keep_permissions_and_follow_symlinks(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text(PREVIOUS)
    os.chmod(real, 0o640)
    link = tmp_path / "link.txt"
    os.symlink(real, link)
    atomicio.write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new" and (real.stat().st_mode & 0o777) == 0o640


def test_stale_temps_of_live_processes_are_kept(tmp_path):
    mine = atomicio.temp_name(tmp_path / "x.txt")
    mine.write_text("in progress")
    dead = tmp_path / f".y.txt.corrkit-tmp-{_dead_pid()}-0123abcd.txt"
    dead.write_text("stale")
    removed = atomicio.clean_stale_temps(tmp_path)
    assert removed == [dead] and mine.exists()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# --------------------------------------------------------------------------------------------------
# Parameters


def _float_params():
    from corrkit.registry import registry

    reg = registry()
    out = []
    for kind, prefix in (("initialiser", "init."), ("refiner", "")):
        for spec in reg.of_kind(kind):
            for p in spec.params:
                if p.type == "float":
                    out.append((kind, spec.name, prefix + p.name, p))
    return out


FLOATS = _float_params()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999", "NaN"])
@pytest.mark.parametrize("kind, plugin, name, param", FLOATS, ids=[f"{pl}.{n}" for _, pl, n, _ in FLOATS])
def test_non_finite_float_parameters_are_refused_with_the_range(corpus, tmp_path, capsys, monkeypatch, kind,
                                                                plugin, name, param, value):
    _no_loading(monkeypatch)
    selector = ["--init", plugin] if kind == "initialiser" else ["--refine", plugin]
    code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), *selector, "--set", f"{name}={value}",
                 "--quiet"])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and f"parameter '{param.name}' must be a finite number" in line, line
    if param.low is not None:
        assert f"{param.low}," in line  # the valid range is stated


def test_a_zero_descriptor_weight_is_refused(corpus, capsys, monkeypatch):
    """w_desc is the only term not homogeneous in C: with it at 0 (e.g. all four weights 0), C = 0."""
    _no_loading(monkeypatch)
    args = ["match", str(corpus / SOURCE), str(corpus / TARGET), "--quiet"]
    for sets in (["init.w_desc=0"], ["init.w_desc=0", "init.w_lap=0", "init.w_comm=0", "init.w_orient=0"]):
        code = main(args + [x for s in sets for x in ("--set", s)])
        line = _one_line(capsys.readouterr().err)
        assert code == 2 and "'w_desc' = 0.0 is outside (0.0, inf)" in line, line


def test_sizes_above_the_shapes_are_clipped_with_a_warning(corpus, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "m.txt"
    with pytest.warns(UserWarning) as caught:
        code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--refine", "ifm", "--set", "k_max=30",
                     "--set", "k_step=10", "--set", "samples=20", "--set", "sinkhorn_knn=150", "--set",
                     "init.descriptor_k=900", "--set", "smooth_steps=0", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    text = " | ".join(str(w.message) for w in caught)
    assert "'descriptor_k' = 900 is more than the 642 vertices of the smaller shape; using 642" in text
    assert "'sinkhorn_knn' = 150 is more than samples=20; using 20" in text
    assert "'samples' = 20 is less than k_max=30; using 30" in text
    assert len(np.loadtxt(out, dtype=np.int64)) == 642


def test_mwp_samples_are_raised_to_the_initial_map_size(corpus, tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.warns(UserWarning, match="'samples' = 20 is less than the initial map's basis size 30"):
        code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--refine", "mwp", "--set", "samples=20",
                     "--set", "iterations=2", "--set", "init.descriptor_k=50", "--quiet"])
    assert code == 0


def test_param_coercion_edges():
    from corrkit.errors import ParameterError
    from corrkit.registry import Param

    f = Param("w", "float", 1.0, "a weight", low=0.0, low_exclusive=True)
    assert f.coerce("2.5") == 2.5
    for bad in ("nan", "inf", float("nan"), 10**400, "0", 0.0, "-1"):
        with pytest.raises(ParameterError):
            f.coerce(bad)
    i = Param("k", "int", 5, "k", low=2, high=10)
    for bad in (float("inf"), float("nan"), "1e3", 2.5, "9" * 5000):
        with pytest.raises(ParameterError):
            i.coerce(bad)
    assert "(0.0..]" in f.describe()


# --------------------------------------------------------------------------------------------------
# Plugins: built-in names win, broken plugins are listed and skipped


_CLASH = '''
from corrkit.registry import Param, PluginSpec
MANIFEST = [PluginSpec(kind="refiner", name="zoomout", label="Third-party ZoomOut",
                       description="A plugin that takes a built-in's name.", target="corrkit_clash_impl:refine",
                       params=(Param("k_max", "int", 10, "unused"),))]
'''
_CLASH_IMPL = '''
from corrkit.maps import RefineState, fmap_to_p2p
def refine(source, target, init, k_max=10):
    import sys
    print("third-party zoomout ran", file=sys.stderr)
    k = min(init.C.shape)
    p2p = fmap_to_p2p(init.C, source.eigenbasis(k)[1], target.eigenbasis(k)[1])
    yield RefineState(0, k, init.C, energy=0.0, final=True, _p2p=p2p)
'''


def _dist(root: Path, dist: str, module: str, source: str, extra: dict | None = None) -> None:
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    for name, text in (extra or {}).items():
        (root / f"{name}.py").write_text(textwrap.dedent(text))
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[corrkit.plugins]\n{module} = {module}:MANIFEST\n")


@pytest.fixture(scope="module")
def hostile_plugins(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    _dist(root, "corrkit-clash", "corrkit_clash", _CLASH, {"corrkit_clash_impl": _CLASH_IMPL})
    _dist(root, "corrkit-exits", "corrkit_exits", "raise SystemExit('plugin says bye')\n")
    _dist(root, "corrkit-interrupts", "corrkit_interrupts", "raise KeyboardInterrupt\n")
    _dist(root, "corrkit-base", "corrkit_base", "class Odd(BaseException):\n    pass\nraise Odd('odd')\n")
    return root


def test_plugins_lists_clashes_and_broken_plugins(hostile_plugins, tmp_path):
    r = _cli("plugins", env=_env(tmp_path, PYTHONPATH=str(hostile_plugins)))
    assert r.returncode == 0, r.stderr
    assert "zoomout: ZoomOut  [refiners" in r.stdout  # the built-in keeps its name
    assert "corrkit-clash:zoomout: Third-party ZoomOut" in r.stdout
    for fragment in ("declares the refiner 'zoomout', which is a built-in name", "'corrkit-clash:zoomout'",
                     "SystemExit: plugin says bye", "corrkit_interrupts", "KeyboardInterrupt", "Odd: odd"):
        assert fragment in r.stderr, r.stderr
    assert r.stderr.count("built-in name") == 1  # warned once


def test_match_uses_the_builtin_and_the_qualified_name_picks_the_plugin(corpus, hostile_plugins, tmp_path):
    env = _env(tmp_path, PYTHONPATH=str(hostile_plugins))
    r = _cli("match", corpus / SOURCE, corpus / TARGET, "--out", tmp_path / "m.txt", *FAST, env=env)
    assert r.returncode == 0, r.stderr
    assert "third-party zoomout ran" not in r.stderr
    assert r.stderr.count("built-in name") == 1, r.stderr  # one warning line, the run goes on
    r = _cli("match", corpus / SOURCE, corpus / TARGET, "--refine", "corrkit-clash:zoomout",
             "--set", "init.descriptor_k=50", "--quiet", env=env)
    assert r.returncode == 0 and "third-party zoomout ran" in r.stderr, r.stderr


def test_a_real_interrupt_during_discovery_still_stops(monkeypatch):
    from corrkit import registry as reg_mod

    class EP:
        name, value, dist = "slow", "slow_plugin:MANIFEST", None

        def load(self):
            signal.raise_signal(signal.SIGINT)  # a real Ctrl-C while a plugin imports
            return []

    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: [EP()])
    with pytest.raises(KeyboardInterrupt):
        reg_mod.discover()


# --------------------------------------------------------------------------------------------------
# Landmarks in blocks, and the app's command line


def test_landmark_blocks_give_the_same_initial_map(corpus, monkeypatch):
    from corrkit import initial
    from corrkit.shape import Shape

    src, tgt = Shape.load(corpus / SOURCE), Shape.load(corpus / TARGET)
    rng = np.random.default_rng(0)
    lms = np.stack([rng.choice(src.n_vertices, 40, replace=False), rng.choice(tgt.n_vertices, 40, replace=False)], 1)
    params = {"k": 12, "descriptor_k": 40, "landmark_energies": 4}
    whole = initial.descriptor_fmap(src, tgt, lms, **params)
    monkeypatch.setattr(initial, "LANDMARK_BLOCK_VALUES", 1)  # one landmark per block
    calls = []
    real = initial.shape_descriptors

    def spy(shape, landmarks, descriptor, values):
        calls.append(None if landmarks is None else len(landmarks))
        return real(shape, landmarks, descriptor, values)

    monkeypatch.setattr(initial, "shape_descriptors", spy)
    blocks = initial.descriptor_fmap(src, tgt, lms, **params)
    assert calls == ([None] + [1] * 40) * 2  # the built-in layout passes the check: no fallback call
    np.testing.assert_allclose(blocks.C, whole.C, rtol=1e-9, atol=1e-12)
    assert blocks.info["descriptors"] == whole.info["descriptors"]


def test_app_size_is_bounded():
    from corrkit_app.main import _parse_size

    assert _parse_size("1600x700") == (1600, 700)
    for bad in ("30000x30000", "100x100", "axb", "9000x10"):
        with pytest.raises(SystemExit, match="--size"):
            _parse_size(bad)


@pytest.mark.parametrize("what", ["missing", "fifo", "dev-zero"])
def test_app_names_a_bad_file_on_its_command_line(corpus, tmp_path, capsys, what):
    from corrkit_app.main import main as app_main

    bad = {"missing": tmp_path / "nope.off", "fifo": tmp_path / "pipe.txt", "dev-zero": tmp_path / "zero.txt"}[what]
    if what == "fifo":
        os.mkfifo(bad)
    elif what == "dev-zero":
        os.symlink("/dev/zero", bad)
    argv = ([str(bad), str(corpus / TARGET)] if what == "missing"
            else [str(corpus / SOURCE), str(corpus / TARGET), "--landmarks", str(bad)])
    code = app_main([*argv, "--screenshot", str(tmp_path / "x.png")])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and line.startswith("corrkit-app: error: ") and str(bad) in line, line
    assert {"missing": "not found", "fifo": "named pipe", "dev-zero": "character device"}[what] in line


def test_the_app_starts_fresh_from_a_damaged_autosave(qtbot, make_window, mesh_pair, dialogs):
    from corrkit_app import autosave

    path = autosave.autosave_path(mesh_pair.source, mesh_pair.target)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('{"version": 1, "n_source_file_vertices": 800, "n_target_file_vertices": 800, '
                    '"landmarks": [{"source": Infinity, "target": 1, "name": "a", "uid": 1}], "view": [1]}')
    w = make_window()
    from app_fixtures import open_and_wait

    open_and_wait(qtbot, w, mesh_pair.source, mesh_pair.target)
    assert w.model.has_pair and w.model.landmarks == []
    assert not [t for level, t in w.messages if level == "error"]
    warning = [t for level, t in w.messages if level == "warning" and "autosave is damaged" in t]
    assert warning and "Unexpected" not in warning[0] and "starting without it" in warning[0]
    kept = list(path.parent.glob(f"{path.stem}.broken-*"))
    assert len(kept) == 1 and "Infinity" in kept[0].read_text()
    w.write_autosave()
    assert autosave.read_autosave(path) is not None  # a fresh, valid autosave


def test_unknown_errors_are_never_the_message(corpus, tmp_path, capsys, monkeypatch):
    """Every corpus reader error is a CorrkitError: the CLI never prints 'internal error' for them."""
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    for name in ("session_deep.json", "session_huge_digits.json", "session_null.json"):
        assert main(["export", str(corpus / name), str(tmp_path / "o")]) == 2
        assert "internal error" not in capsys.readouterr().err
    assert issubclass(atomicio.OutputError, CorrkitError)
