"""``corrkit-app`` on the command line: help without heavy imports, headless screenshots, errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from app_fixtures import ARTIFACTS

pytestmark = pytest.mark.gui


def _env(tmp_path) -> dict:
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("QT_QPA_PLATFORM", None)  # the program must pick the offscreen platform itself
    env["CORRKIT_AUTOSAVE_DIR"] = str(tmp_path / "autosave")
    env["CORRKIT_CACHE_DIR"] = str(tmp_path / "cache")
    return env


def _run(args, tmp_path, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "corrkit_app.main", *args],
        env=_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_help_imports_no_qt_or_open3d(tmp_path):
    code = (
        "import sys, corrkit_app.main as m\n"
        "try:\n    m.main(['--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [k for k in ('PySide6', 'open3d', 'pymeshlab') if k in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=_env(tmp_path), capture_output=True, text=True, timeout=60)
    assert "--screenshot" in out.stdout and "--landmarks" in out.stdout and "--sample" in out.stdout
    assert "HEAVY []" in out.stdout


def test_screenshot_without_display(tmp_path, mesh_pair):
    """Runs the app's real import order (Qt, then open3d, then pymeshlab) in a fresh process."""
    out = tmp_path / "shot.png"
    lm = tmp_path / "lm.txt"
    lm.write_text("0 5  # first\n100 200  # second\n")
    res = _run(
        [
            str(mesh_pair.source),
            str(mesh_pair.target),
            "--map",
            str(mesh_pair.gt),
            "--landmarks",
            str(lm),
            "--screenshot",
            str(out),
            "--size",
            "1200x560",
        ],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert out.exists() and out.stat().st_size > 10_000
    assert "Aborted" not in res.stderr and "malloc" not in res.stderr
    from PySide6.QtGui import QImage

    img = QImage(str(out))
    assert img.width() >= 800 and img.height() >= 400


def test_screenshot_of_bad_file_fails_cleanly(tmp_path, mesh_pair):
    bad = tmp_path / "bad.off"
    bad.write_text("this is not a mesh\n")
    res = _run([str(bad), str(mesh_pair.target), "--screenshot", str(tmp_path / "x.png")], tmp_path)
    assert res.returncode == 1
    assert "bad.off" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x.png").exists()


def test_argument_errors(tmp_path):
    res = _run(["only_one.off"], tmp_path)
    assert res.returncode == 2 and "both SOURCE and TARGET" in res.stderr
    res = _run(["--screenshot", "x.png"], tmp_path)
    assert res.returncode == 2 and "needs SOURCE TARGET or --sample" in res.stderr


def test_sample_screenshot(tmp_path):
    from corrkit_app.files import sample_pair

    try:
        sample_pair()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"sample pair not available: {exc}")
    ARTIFACTS.mkdir(exist_ok=True)
    out = ARTIFACTS / "sample_screenshot.png"
    res = _run(["--sample", "--screenshot", str(out)], tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert Path(out).stat().st_size > 10_000
