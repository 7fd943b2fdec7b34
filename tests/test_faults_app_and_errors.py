"""The app's command line and autosave, and the CLI's error messages (issue 11): a bad file or size
is one line naming it, a damaged autosave starts fresh, an internal error is one line with status 1."""

from __future__ import annotations

import os

import pytest
from fault_fixtures import SOURCE, TARGET, one_line

from corrkit import atomicio
from corrkit.cli import main
from corrkit.errors import CorrkitError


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
    line = one_line(capsys.readouterr().err)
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


def test_an_internal_error_is_one_line_with_status_1_and_the_previous_output_kept(corpus, tmp_path, capsys,
                                                                                  monkeypatch):
    """Exit status 1 (a bug, not the user's): one line naming the exception, no traceback unless --debug."""
    import corrkit.pipeline

    def broken(*args, **kwargs):
        raise RuntimeError("simulated bug in the pipeline")

    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(corrkit.pipeline, "run_match", broken)
    out = tmp_path / "map.txt"
    out.write_text("previous\n")
    args = ["match", str(corpus / SOURCE), str(corpus / TARGET), "--out", str(out), "--quiet"]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("corrkit: internal error: RuntimeError: simulated bug"), err
    assert "--debug" in err[0] and out.read_text() == "previous\n"
    with pytest.raises(RuntimeError, match="simulated bug"):
        main([*args, "--debug"])
