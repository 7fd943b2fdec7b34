"""benchmarks/README.md lists every benchmark script, and every script says what it is for."""
from __future__ import annotations

import ast
import re
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def listed_scripts() -> set[str]:
    """The script names in the README's tables."""
    text = (BENCHMARKS / "README.md").read_text(encoding="utf-8")
    return set(re.findall(r"^\| `([\w.]+\.py)` \|", text, flags=re.MULTILINE))


def test_every_script_is_listed_and_every_listed_script_exists():
    scripts = {p.name for p in BENCHMARKS.glob("*.py")}
    listed = listed_scripts()
    fix = "run python benchmarks/make_index.py"
    assert not scripts - listed, f"not in benchmarks/README.md ({fix}): {sorted(scripts - listed)}"
    assert not listed - scripts, f"listed but missing ({fix}): {sorted(listed - scripts)}"


def test_every_script_has_a_module_docstring():
    missing = [p.name for p in sorted(BENCHMARKS.glob("*.py"))
               if not (ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) or "").strip()]
    assert not missing, f"benchmark scripts without a docstring saying what they measure: {missing}"


def test_the_index_is_rendered_from_the_docstrings(tmp_path, monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_index", BENCHMARKS / "make_index.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    script = tmp_path / "demo_study.py"
    script.write_text('"""Measures a demo. Second sentence is left out."""\n', encoding="utf-8")
    assert module.purpose(script) == "Measures a demo."
    pages = {"docs/studies/demo.md": "run `python benchmarks/demo_study.py`", "docs/other.md": "my_demo_study.py"}
    assert module.quoting_pages("demo_study.py", pages) == ["docs/studies/demo.md"]
    expected = "| `demo_study.py` | Measures a demo. | [studies/demo.md](../docs/studies/demo.md) |"
    assert module.row(script, pages) == expected
