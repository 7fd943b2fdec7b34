"""Shared pieces of the fault tests (issue 11): the corpus pair of ``tests/corpus/make_corpus.py``,
the CLI in a subprocess, and the checks that a run's previous outputs survive it. Registered in
``tests/conftest.py`` (``pytest_plugins``); the test modules import the helpers by name.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import SOURCE, TARGET, build  # noqa: E402

from corrkit import atomicio  # noqa: E402

__all__ = ["FAST", "PREVIOUS", "SOURCE", "TARGET", "assert_previous", "cli_env", "no_loading", "one_line",
           "previous_outputs", "run_cli", "temps"]

FAST = ["--set", "k_max=30", "--set", "k_step=5", "--set", "init.descriptor_k=50", "--quiet"]
PREVIOUS = "previous result\n"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("corpus")
    build(out)
    return out


def temps(folder: Path) -> list[str]:
    return sorted(p.name for p in Path(folder).iterdir() if atomicio.is_temp_name(p.name))


def cli_env(tmp_path, **extra):
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(tmp_path / "cache"), **extra}
    env.pop("CORRKIT_TEST_PAUSE", None)
    env.update(extra)
    return env


def run_cli(*args, env, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout, **kw)


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def previous_outputs(folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"--out": folder / "map.txt", "--fmap": folder / "C.npy", "--session": folder / "s.json"}
    for p in paths.values():
        p.write_text(PREVIOUS)
    return paths


def assert_previous(paths: dict[str, Path]) -> None:
    for option, p in paths.items():
        assert p.read_text() == PREVIOUS, option
    assert temps(next(iter(paths.values())).parent) == []


def no_loading(monkeypatch):
    from corrkit.shape import Shape

    def refuse(*a, **k):
        raise AssertionError("the mesh was loaded before the output path was checked")

    monkeypatch.setattr(Shape, "load", refuse)
