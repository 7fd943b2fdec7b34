"""Packaging metadata: one version, the dev extra and the dev dependency group in step, declared markers."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")


@pytest.fixture(scope="module")
def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _name(requirement: str) -> str:
    """The distribution name of a requirement string, normalised (PEP 503), without extras or versions."""
    return re.sub(r"[-_.]+", "-", re.match(r"\s*([A-Za-z0-9._-]+)", requirement).group(1)).lower()


def _group(groups: dict, name: str) -> list[str]:
    """A PEP 735 group with its ``include-group`` entries expanded."""
    out = []
    for item in groups[name]:
        out += _group(groups, item["include-group"]) if isinstance(item, dict) else [item]
    return out


def _extra(extras: dict, name: str) -> list[str]:
    """An extra with its self-references (``corrkit[a,b]``) expanded."""
    out = []
    for req in extras[name]:
        m = re.fullmatch(r"corrkit\[([^\]]+)\]", req.replace(" ", ""))
        out += [r for sub in m.group(1).split(",") for r in _extra(extras, sub)] if m else [req]
    return out


def test_version_has_one_source(pyproject):
    """The version is read from corrkit/__init__.py, and the installed metadata agrees with it."""
    from importlib.metadata import version

    import corrkit

    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "corrkit.__version__"}
    tree = ast.parse((ROOT / "corrkit" / "__init__.py").read_text(encoding="utf-8"))
    literal = next(n.value.value for n in tree.body if isinstance(n, ast.Assign)
                   and any(getattr(t, "id", None) == "__version__" for t in n.targets))
    assert corrkit.__version__ == literal == version("corrkit")


def test_dev_extra_and_dev_group_install_the_same_tools(pyproject):
    """``pip install -e ".[dev]"`` (setup.sh) and ``pip install --group dev`` must not drift apart."""
    extras, groups = pyproject["project"]["optional-dependencies"], pyproject["dependency-groups"]
    dev_extra = {r.replace(" ", "") for r in _extra(extras, "dev")}
    dev_group = {r.replace(" ", "") for r in _group(groups, "dev")}
    assert dev_group <= dev_extra, f"in the dev group but not the dev extra: {sorted(dev_group - dev_extra)}"
    assert {_name(r) for r in _group(groups, "docs")} == {_name(r) for r in extras["docs"]}
    # The dev extra also installs what the app tests import.
    assert {"pyside6", "open3d", "pytest-qt", "matplotlib"} <= {_name(r) for r in dev_extra}


def test_core_install_has_no_plotting_or_gui_dependency(pyproject):
    """``pip install .`` stays light: the metrics exporter must work without matplotlib (see test_export)."""
    core = {_name(r) for r in pyproject["project"]["dependencies"]}
    assert not core & {"matplotlib", "pyside6", "open3d", "pyqtgraph"}


def test_every_marker_used_in_the_tests_is_declared(pyproject):
    """``--strict-markers`` is on, so an undeclared marker fails collection; this names the culprit."""
    ini = pyproject["tool"]["pytest"]["ini_options"]
    assert "--strict-markers" in ini["addopts"].split()
    declared = {m.split(":")[0].strip() for m in ini["markers"]}
    builtin = {"parametrize", "skip", "skipif", "xfail", "usefixtures", "filterwarnings"}
    used = set()
    for path in [*ROOT.joinpath("tests").glob("*.py")]:
        used |= set(re.findall(r"pytest\.mark\.([A-Za-z_]\w*)", path.read_text(encoding="utf-8")))
    assert used - builtin <= declared, f"undeclared markers: {sorted(used - builtin - declared)}"


def test_license_file_matches_the_metadata(pyproject):
    assert pyproject["project"]["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "the corrkit authors" in text
