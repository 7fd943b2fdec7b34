"""``corrkit-app --run``: a finished run with its plot, headless; errors in one line."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from app_fixtures import ARTIFACTS

pytestmark = pytest.mark.gui


def _run(args, tmp_path, timeout=600):
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("QT_QPA_PLATFORM", None)
    env["CORRKIT_AUTOSAVE_DIR"] = str(tmp_path / "autosave")
    env["CORRKIT_CACHE_DIR"] = str(tmp_path / "cache")
    return subprocess.run([sys.executable, "-m", "corrkit_app.main", *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_sample_run_screenshot_shows_the_finished_run(tmp_path):
    from PySide6.QtGui import QImage

    ARTIFACTS.mkdir(exist_ok=True)
    out = ARTIFACTS / "app_run_screenshot.png"
    res = _run(["--sample", "--run", "ifm*", "--set", "k_max=60", "--screenshot", str(out)], tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    # 30, 35, ..., 60, then 2 smooth steps
    assert "finished after 9 steps (k = 60)" in res.stdout and "CQC AUC" in res.stdout
    img = QImage(str(out))
    assert img.width() == 1600 and img.height() == 700
    # the plot pane (right third) holds the blue curve of run 1
    blue = 0
    for x in range(1100, 1590, 3):
        for y in range(80, 600, 3):
            c = img.pixelColor(x, y)
            blue += c.blue() > 150 and c.red() < 80 and c.green() < 150
    assert blue > 30


def test_run_errors_are_one_line(tmp_path):
    res = _run(["--sample", "--run", "nope", "--screenshot", str(tmp_path / "x.png")], tmp_path)
    assert res.returncode == 2 and "no refiner called 'nope'" in res.stderr and "ifm*" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "x.png").exists()
    res = _run(["--sample", "--set", "k_max=3", "--screenshot", str(tmp_path / "x.png")], tmp_path)
    assert res.returncode == 2 and "--set needs --run" in res.stderr
    res = _run(["--sample", "--run", "ifm", "--set", "k_max=1", "--screenshot", str(tmp_path / "x.png")], tmp_path)
    assert res.returncode == 2 and "'k_max' = 1 is outside" in res.stderr
