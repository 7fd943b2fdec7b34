"""mkdocs hooks: the API reference pages and the table of built-in plugins, generated at build time.

- One page per public module of ``corrkit`` (every ``corrkit/*.py`` not starting with ``_``), in
  the groups of :data:`GROUPS`; a module not listed there goes to "More modules", so a new module
  is documented without editing this file or the nav.
- ``<!-- corrkit:plugin-reference -->`` in a page becomes the list of installed plugins with their
  declared parameters, read from the registry (so it always matches ``corrkit plugins``).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sphinx_roles import markdown_docstring  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "corrkit"
MARKER = "<!-- corrkit:plugin-reference -->"

#: Reference sections and the modules they hold, in reading order.
GROUPS: dict[str, list[str]] = {
    "Shapes and meshes": ["shape", "meshio", "meshformats", "plyio", "polygons", "components", "geometry",
                          "samples", "derive"],
    "Point clouds and partial shapes": ["pointio", "pointcloud", "orientation", "partial", "partial_init",
                                        "partial_refine"],
    "Spectral geometry": ["spectral", "descriptors", "wavelets"],
    "Maps": ["maps", "fmap", "initial", "hypotheses", "map_scores", "sinkhorn", "constraints"],
    "Refiners": ["refine", "ifm", "wavelet_loop", "smooth_steps"],
    "Correcting maps": ["confidence", "confidence_signals", "suggest", "rematch"],
    "Pipeline and plugins": ["pipeline", "plugin_spec", "registry"],
    "Evaluation and benchmarks": ["evaluation", "metrics", "bench", "bench_cli", "bench_report", "datasets"],
    "Many shapes": ["batch", "batch_scheduler", "batch_plan", "batch_tasks", "batch_output", "batch_progress",
                    "batch_cli"],
    "Files and exports": ["mapio", "landmarks", "pickpoints", "export", "session", "atomicio", "output_checks",
                          "inputs", "jsoncheck"],
    "Runtime": ["threads", "cancel", "allocator", "errors", "cli", "cli_match"],
}
OTHER = "More modules"


def public_modules() -> list[str]:
    """The module names of ``corrkit/*.py`` that are public (no leading underscore)."""
    return sorted(p.stem for p in PACKAGE.glob("*.py") if not p.stem.startswith("_"))


def grouped_modules() -> dict[str, list[str]]:
    """:data:`GROUPS` restricted to existing modules, plus the unlisted ones under :data:`OTHER`."""
    present = set(public_modules())
    groups = {title: [m for m in mods if m in present] for title, mods in GROUPS.items()}
    listed = {m for mods in GROUPS.values() for m in mods}
    extra = sorted(present - listed)
    if extra:
        groups[OTHER] = extra
    return {title: mods for title, mods in groups.items() if mods}


def module_summary(name: str) -> str:
    """First line of a module's docstring, read without importing it."""
    tree = ast.parse((PACKAGE / f"{name}.py").read_text(encoding="utf-8"))
    doc = ast.get_docstring(tree) or ""
    return markdown_docstring(doc.strip().splitlines()[0]) if doc.strip() else ""


def _api_page(name: str) -> str:
    """The module's reference page: its docstring as the page, its heading as the title."""
    return f"::: corrkit.{name}\n    options:\n      heading_level: 1\n"


def _api_index() -> str:
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings of the public modules of `corrkit` (the headless core). Import",
        "what you need, e.g. `from corrkit.shape import Shape`: the package imports its heavy modules",
        "lazily. Shapes and conventions are stated in each docstring; see also",
        "[file formats and index conventions](../formats.md).",
        "",
    ]
    for title, mods in grouped_modules().items():
        lines += [f"## {title}", "", "| module | what |", "|---|---|"]
        lines += [f"| [`corrkit.{m}`]({m}.md) | {module_summary(m).replace('|', '/')} |" for m in mods]
        lines.append("")
    return "\n".join(lines)


def _complete_api_section(items: list) -> None:
    """Fill every "API reference" section of ``items`` (at any depth of the nav) with the module pages."""
    for item in items:
        if not isinstance(item, dict):
            continue
        for key, value in item.items():
            if key == "API reference":
                section = [entry for entry in value if entry == "api/index.md"] or ["api/index.md"]
                for title, mods in grouped_modules().items():
                    section.append({title: [{f"corrkit.{m}": f"api/{m}.md"} for m in mods]})
                item[key] = section
            elif isinstance(value, list):
                _complete_api_section(value)


def on_config(config: Any, **kwargs: Any) -> Any:
    """Complete the "API reference" nav section with one entry per module, by group."""
    _complete_api_section(config["nav"] or [])
    return config


def on_files(files: Files, config: Any, **kwargs: Any) -> Files:
    """Add the generated reference pages (they exist only in the build)."""
    for mods in grouped_modules().values():
        for m in mods:
            files.append(File.generated(config, f"api/{m}.md", content=_api_page(m)))
    if files.get_file_from_path("api/index.md") is None:
        files.append(File.generated(config, "api/index.md", content=_api_index()))
    return files


def plugin_reference() -> str:
    """Markdown for every registered plugin, by kind, with its declared parameters."""
    from corrkit.registry import KINDS, registry

    reg = registry(refresh=True)
    out = []
    for kind in KINDS:
        specs = reg.of_kind(kind)
        out.append(f"### {kind.capitalize()}s\n")
        if not specs:
            out.append("None installed.\n")
        for spec in specs:
            out.append(f"#### `{spec.name}`: {spec.title}\n\n{spec.description}\n")
            if spec.params:
                out.append("| parameter | type | default | range | help |\n|---|---|---|---|---|")
                for p in spec.params:
                    if p.choices:
                        rng = " \\| ".join(f"`{c}`" for c in p.choices)
                    elif p.low is not None or p.high is not None:
                        rng = f"{'' if p.low is None else p.low} … {'' if p.high is None else p.high}"
                    else:
                        rng = ""
                    typ = p.type + (" or none" if p.optional else "")
                    text = p.help.replace("|", "\\|")
                    out.append(f"| `{p.name}` | {typ} | `{p.default!r}` | {rng} | {text} |")
                out.append("")
    return "\n".join(out)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """Replace the plugin-reference marker with the generated list."""
    return markdown.replace(MARKER, plugin_reference()) if MARKER in markdown else markdown
