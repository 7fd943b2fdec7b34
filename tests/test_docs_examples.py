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


def test_the_plugin_guide_example_is_a_working_third_party_plugin(tmp_path):
    """docs/plugins.md's three files, installed as written, give a refiner that corrkit match runs."""
    text = (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")
    files = dict(re.findall(r'^```(?:python|toml) title="([^" ]+)[^"]*"\n(.*?)^```', text, flags=re.S | re.M))
    assert {"my_refiner/manifest.py", "my_refiner/impl.py", "pyproject.toml"} <= set(files)
    package = tmp_path / "my-refiner"  # the folder layout the guide shows
    for name in ("my_refiner/manifest.py", "my_refiner/impl.py", "pyproject.toml"):
        (package / name).parent.mkdir(parents=True, exist_ok=True)
        (package / name).write_text(files[name], encoding="utf-8")
    (package / "my_refiner" / "__init__.py").write_text("")
    # Installed by pip from that pyproject.toml, as the guide says (offline: no build isolation, no deps;
    # into a folder of its own so the test environment is left as it was).
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                        "--no-index", "--target", str(site), str(package)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert any(site.glob("my_refiner-0.1.dist-info/entry_points.txt"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    from corrkit.samples import sample_pair

    sample = sample_pair()
    out = tmp_path / "map.txt"
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", sample["source"], sample["target"],
                        "--refine", "identity", "--set", "steps=3", "--out", out], capture_output=True, text=True,
                       env=env)
    assert r.returncode == 0, r.stderr
    assert "with fmap + identity" in r.stdout and out.is_file()
    assert "3/3" in r.stderr  # the declared total_steps drives the progress bar
