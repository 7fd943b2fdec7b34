"""The Python examples of README.md and docs/*.md run as printed (each in a fresh process)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]


def _blocks() -> list[tuple[str, str]]:
    """(where, code) for every distinct ```python block; identical copies are run once."""
    seen: dict[str, str] = {}
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in re.finditer(r"^```python\n(.*?)^```", text, flags=re.S | re.M):
            line = text[: m.start()].count("\n") + 1
            seen.setdefault(m.group(1), f"{page.relative_to(ROOT)}:{line}")
    return [(where, code) for code, where in seen.items()]


BLOCKS = _blocks()


def test_the_readme_has_a_library_example():
    assert any(where.startswith("README.md") for where, _ in BLOCKS)


@pytest.mark.parametrize("where, code", BLOCKS, ids=[w for w, _ in BLOCKS])
def test_example_runs(where, code, tmp_path):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env,
                       timeout=600)
    assert r.returncode == 0, f"{where}:\n{r.stderr}"
