"""Faults while corrkit writes its outputs (issue 11): signals, kill -9, full disk, file-size limits,
and the atomic writes and transactions that make them harmless. Real processes where the fault is
a process's fate (signals, limits, kills); the corpus pair of ``tests/corpus/make_corpus.py`` as
the meshes (``tests/fault_fixtures.py``).

Every output is checked before any work and written atomically in one transaction at the end
(``corrkit.atomicio``): after any of these faults the previous files are intact, byte for byte,
and no temporary file is left once the next run has looked at the folder. The other faults of
issue 11 (output paths, parameters, plugins, the app and the error messages) are in
``tests/test_faults_*.py``.
"""


from __future__ import annotations

import errno
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from fault_fixtures import (
    FAST,
    PREVIOUS,
    SOURCE,
    TARGET,
    assert_previous,
    cli_env,
    one_line,
    previous_outputs,
    run_cli,
    temps,
)

from corrkit import atomicio

# --------------------------------------------------------------------------------------------------
# Full disk and file-size limits


def _limit(nbytes):
    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return apply


def test_file_size_limit_is_refused_before_the_work(corpus, tmp_path):
    folder = tmp_path / "outs"
    paths = previous_outputs(folder)
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", corpus / SOURCE, corpus / TARGET,
                        "--out", paths["--out"], *FAST], capture_output=True, text=True, env=cli_env(tmp_path),
                       preexec_fn=_limit(1000), timeout=300)
    line = one_line(r.stderr)
    assert r.returncode == 2 and "file-size limit (ulimit -f) is 1000 bytes" in line and "map.txt" in line, line
    assert_previous(paths)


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
    assert target.read_text() == PREVIOUS and temps(tmp_path) == []


def test_a_full_disk_keeps_the_previous_file(tmp_path, monkeypatch):
    """Writes that fail with ENOSPC (the temporary file replaced by /dev/full): the target is untouched."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    target = tmp_path / "map.txt"
    target.write_text(PREVIOUS)
    monkeypatch.setattr(atomicio._Pending, "open_fd", lambda self: os.open("/dev/full", os.O_WRONLY))
    with pytest.raises(atomicio.OutputError, match="the disk is full. Free some space"):
        atomicio.save_txt(target, np.arange(100000))
    assert target.read_text() == PREVIOUS and temps(tmp_path) == []


def test_room_is_checked_against_free_space(tmp_path):
    st = os.statvfs(tmp_path)
    free = st.f_bavail * st.f_frsize
    with pytest.raises(atomicio.OutputError, match="are free on its disk"):
        atomicio.check_room({tmp_path / "x.txt": free + 10**12})
    atomicio.check_room({tmp_path / "x.txt": 10})


# --------------------------------------------------------------------------------------------------
# Signals and kills: nothing partial, the previous outputs intact


def _start_paused(corpus, tmp_path, folder, point, extra=()):
    paths = previous_outputs(folder)
    env = cli_env(tmp_path, CORRKIT_TEST_PAUSE=f"{point}:120")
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
    (signal.SIGINT, 130, "search"),  # Ctrl-C during the initial map's hypothesis search
])
def test_a_signal_leaves_the_previous_outputs_intact(corpus, tmp_path, sig, status, point):
    folder = tmp_path / "outs"
    proc, paths = _start_paused(corpus, tmp_path, folder, point)
    if point == "after-write":  # the new outputs sit in temporary files, not yet renamed
        assert len(temps(folder)) == 3
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert err.strip().splitlines()[-1].startswith("corrkit: interrupted"), err
    assert_previous(paths)


def test_kill_9_while_writing_then_the_next_run_cleans_up(corpus, tmp_path):
    folder = tmp_path / "outs"
    proc, paths = _start_paused(corpus, tmp_path, folder, "after-write")
    stale = temps(folder)
    assert len(stale) == 3
    proc.kill()  # SIGKILL: no handler runs
    proc.wait(timeout=60)
    for p in paths.values():
        assert p.read_text() == PREVIOUS
    assert temps(folder) == stale  # left behind by the killed process
    r = run_cli("match", corpus / SOURCE, corpus / TARGET, "--out", paths["--out"], *FAST, env=cli_env(tmp_path))
    assert r.returncode == 0, r.stderr
    assert temps(folder) == []  # the next run removed them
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
    (stale,) = temps(tmp_path)
    assert (tmp_path / stale).read_text().count("\n") == 5001  # the partial data went to the temporary file
    atomicio.write_text(tmp_path / "other.txt", "next run\n")  # any later write into the folder
    assert temps(tmp_path) == [] and target.read_text() == PREVIOUS


def test_export_interrupted_writes_nothing(corpus, tmp_path):
    session = tmp_path / "s.json"
    r = run_cli("match", corpus / SOURCE, corpus / TARGET, "--session", session, *FAST, env=cli_env(tmp_path))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "exports"
    proc = subprocess.Popen([sys.executable, "-m", "corrkit.cli", "export", str(session), str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=cli_env(tmp_path, CORRKIT_TEST_PAUSE="after-write:120"))
    _wait_for(proc, "corrkit: paused at after-write")
    assert len(temps(out)) > 5
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "corrkit: interrupted" in err, err
    assert list(out.iterdir()) == []


def _tiny_dataset(corpus, folder: Path) -> Path:
    """The corpus pair as a two-shape dataset (meshes + corres/NAME.vts, 1-based)."""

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
    env = cli_env(tmp_path)
    r = run_cli("bench", "--dataset", data, "--pairs", data / "pairs.txt", "--json", tmp_path / "no" / "r.json",
             env=env)
    line = one_line(r.stderr)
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
    assert out.read_text() == PREVIOUS and not (tmp_path / "r.md").exists() and temps(tmp_path) == []


# --------------------------------------------------------------------------------------------------
# Atomic writes and transactions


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
    assert a.read_text() == PREVIOUS and not b.exists() and temps(tmp_path) == []
    with atomicio.output_transaction():
        atomicio.write_text(a, "new a")
        atomicio.write_text(b, "new b")
    assert a.read_text() == "new a" and b.read_text() == "new b" and temps(tmp_path) == []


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


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
@pytest.mark.parametrize("failure", ["disk full", "interrupt", "writer error"])
def test_a_failed_block_keeps_the_destination_and_leaves_no_temp(tmp_path, writer, failure):
    # atomic_write and atomic_path share one failure rule: the temporary file goes, the destination
    # stays as it was, and an OS failure comes out as an OutputError naming the path.
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    raised = {"disk full": OSError(errno.ENOSPC, "No space left on device"), "interrupt": KeyboardInterrupt(),
              "writer error": ValueError("the writer failed")}[failure]
    expected = {"disk full": atomicio.OutputError, "interrupt": KeyboardInterrupt, "writer error": ValueError}
    with pytest.raises(expected[failure]) as info:
        with getattr(atomicio, writer)(dest) as target:
            if writer == "atomic_write":
                target.write("partial")
            else:
                Path(target).write_text("partial")
            raise raised
    if failure == "disk full":
        assert "out.txt" in str(info.value)
    assert dest.read_text() == PREVIOUS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


@pytest.mark.parametrize("writer", ["atomic_write", "atomic_path"])
def test_a_finished_block_replaces_the_destination(tmp_path, writer):
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    with getattr(atomicio, writer)(dest) as target:
        if writer == "atomic_write":
            target.write("new")
        else:
            Path(target).write_text("new")
    assert dest.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_a_path_writer_that_writes_nothing_is_an_error(tmp_path):
    dest = tmp_path / "out.txt"
    dest.write_text(PREVIOUS)
    with pytest.raises(atomicio.OutputError, match="the writer produced no data"):
        with atomicio.atomic_path(dest):
            pass
    assert dest.read_text() == PREVIOUS and sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
