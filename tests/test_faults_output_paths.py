"""Output paths (issue 11): checked before any work starts, each problem one line naming the path,
the problem and the fix; an output that would overwrite an input is refused however it is spelt."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from fault_fixtures import FAST, PREVIOUS, SOURCE, TARGET, cli_env, no_loading, one_line, temps

from corrkit.cli import main

# --------------------------------------------------------------------------------------------------
# Output paths: checked before the work starts, one line naming the path, the problem and the fix


@pytest.mark.parametrize("option", ["--out", "--fmap", "--session", "--export"])
@pytest.mark.parametrize("case", ["missing folder", "folder as file", "parent is a file", "empty", "dev full"])
def test_bad_output_paths_fail_before_any_work(corpus, tmp_path, capsys, monkeypatch, option, case):
    no_loading(monkeypatch)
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
    line = one_line(capsys.readouterr().err)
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
    assert (folder / "source--target_target_to_source.txt").is_file() and temps(folder) == []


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
        env = cli_env(tmp_path, CORRKIT_CACHE_DIR=str(shared / "cache"), HOME=str(shared))
        try:
            r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", str(src), str(tgt), "--out",
                                str(ro / "map.txt"), *FAST], capture_output=True, text=True, env=env, timeout=300,
                               preexec_fn=preexec, cwd=shared)
        except PermissionError:
            pytest.skip("'nobody' cannot run this Python (see test_unwritable_folders_simulated)")
        if "ModuleNotFoundError" in r.stderr or "Permission denied: '/" in r.stderr and "corrkit:" not in r.stderr:
            pytest.skip(f"the unprivileged child cannot import corrkit here: {r.stderr[-200:]}")
        line = one_line(r.stderr)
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
    no_loading(monkeypatch)
    real_open = os.open

    def fake_open(path, flags, *args, **kwargs):
        if ".probe.corrkit-tmp-" in os.fspath(path):
            raise OSError(err, os.strerror(err), os.fspath(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake_open)
    code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--out", str(tmp_path / "m.txt"), *FAST])
    line = one_line(capsys.readouterr().err)
    assert code == 2 and expected in line and "m.txt" in line, line


# --------------------------------------------------------------------------------------------------
# Outputs that would overwrite an input


@pytest.mark.parametrize("spelling", ["same", "dot", "symlink", "hardlink"])
@pytest.mark.parametrize("option, victim", [("--out", "source"), ("--fmap", "target"), ("--session", "landmarks"),
                                            ("--out", "gt")])
def test_an_output_naming_an_input_is_refused(corpus, tmp_path, capsys, monkeypatch, option, victim, spelling):

    no_loading(monkeypatch)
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
    line = one_line(capsys.readouterr().err)
    assert code == 2 and f"{option} would overwrite the" in line and "same file" in line, line
    assert {k: p.read_bytes() for k, p in files.items()} == before


def test_export_folder_holding_an_input_with_an_export_name_is_refused(corpus, tmp_path, capsys, monkeypatch):
    """An earlier export used as the ground truth, and a new export into the same folder."""

    no_loading(monkeypatch)
    src, tgt = tmp_path / "a.off", tmp_path / "b.off"
    shutil.copyfile(corpus / SOURCE, src)
    shutil.copyfile(corpus / TARGET, tgt)
    gt = tmp_path / "a--b_target_to_source.txt"
    gt.write_text("".join(f"{x}\n" for x in json.loads((corpus / "cases.json").read_text())["perm"]))
    code = main(["match", str(src), str(tgt), "--gt", str(gt), "--export", str(tmp_path), *FAST])
    line = one_line(capsys.readouterr().err)
    assert code == 2 and "--export would overwrite the ground-truth file" in line, line
