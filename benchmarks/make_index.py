"""Writes benchmarks/README.md: every script here, its purpose (its docstring's first sentence) and
the pages that quote its figures.

    python benchmarks/make_index.py          # rewrite benchmarks/README.md
    python benchmarks/make_index.py --check  # exit 1 if the README is out of date

Run it after adding, renaming or removing a script; tests/test_benchmarks_index.py fails until then.
"""
from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "benchmarks"

#: The scripts behind the headline figures (docs/results.md and the topic pages), in reading order.
START_HERE = [
    "ifm_faust.py", "point_clouds.py", "partial_shapes.py", "simulated_user.py", "confidence_study.py",
    "correction_maps.py", "scale.py", "batch_faust.py", "match_timing.py", "ifm_speed.py", "ifm_robustness.py",
    "eigensolvers.py", "evaluation_speed.py", "app_frame_time.py", "app_rematch_latency.py", "rematch_latency.py",
    "cancel_latency.py", "point_cloud_laplacian_speed.py", "pyfm_compare.py", "make_scans.py", "faust_gt_check.py",
]
#: Study scripts by topic: (title, file-name pattern); the last pattern takes the rest.
TOPICS = [
    ("Automatic matching (issue 16)", r"^(auto_|search_landmarks|bitcheck)"),
    ("Confidence, suggested landmarks and re-matching (issue 13)",
     r"^(conf|confidence_|suggest_|landmark_weight|correction_common|rematch_candidate|flip1)"),
    ("Partial shapes (issue 14)", r"^(partial_|plane1)"),
    ("Point clouds (issue 14)", r"^(pc1|point_cloud|cloud_)"),
    ("IFM, shared helpers and the rest", r""),
]
INTRO = """# Benchmarks and studies

Scripts that measure corrkit: accuracy on FAUST_r and cat_lion, speed, and the studies behind each
default. None of them is a test, and none runs in CI. Speed scripts print ratios against a baseline
run in the same process; compare figures only within one run. Most read the datasets from
`CORRKIT_DATASETS` (or `--datasets`), and write their records under `benchmarks/results/`.

Set the thread pools before a run, as the pages do:

```bash
export CORRKIT_DATASETS=/path/to/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
python benchmarks/ifm_faust.py --help
```

The exact command of each recorded figure is on the page that quotes it (last column). Study
scripts choose parameters on FAUST_r training shapes 0–79 only; test shapes 80–99 are run once, to
report a choice already made. This file is written by `make_index.py`.
"""


def purpose(path: Path) -> str:
    """The first sentence of a script's module docstring ('' if it has none)."""
    try:
        text = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    except SyntaxError:
        return ""
    paragraph = " ".join(text.strip().split("\n\n")[0].split())
    sentence = re.split(r"(?<=[.])\s", paragraph)[0]
    return sentence if len(sentence) < 160 else sentence[:157].rsplit(" ", 1)[0] + " …"


def quoting_pages(name: str, pages: dict[str, str]) -> list[str]:
    """The pages (paths from the repository root) that name the script."""
    pattern = re.compile(r"(?<![\w/])(benchmarks/)?" + re.escape(name))
    return sorted(rel for rel, text in pages.items() if pattern.search(text))


def row(path: Path, pages: dict[str, str]) -> str:
    """One table row: the script, its purpose, up to three pages that quote it."""
    where = quoting_pages(path.name, pages)
    links = ", ".join(f"[{rel.removeprefix('docs/')}](../{rel})" for rel in where[:3])
    if len(where) > 3:
        links += f" and {len(where) - 3} more"
    return f"| `{path.name}` | {purpose(path).replace('|', '/')} | {links} |"


def index_text() -> str:
    """The whole README.md."""
    pages = {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8")
             for p in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]}
    scripts = sorted(HERE.glob("*.py"))
    header = "| script | what it does | figures in |\n|---|---|---|"
    lines = [INTRO, "## Start here\n", header]
    placed = set(START_HERE)
    lines += [row(HERE / name, pages) for name in START_HERE if (HERE / name).exists()]
    for title, pattern in TOPICS:
        chosen = [p for p in scripts if p.name not in placed and re.search(pattern, p.name)]
        placed.update(p.name for p in chosen)
        lines += [f"\n## {title}\n", header] + [row(p, pages) for p in chosen]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the README, or with ``--check`` report whether it is current."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if README.md is out of date")
    args = parser.parse_args(argv)
    target = HERE / "README.md"
    text = index_text()
    if args.check:
        current = target.read_text(encoding="utf-8") if target.exists() else ""
        if current != text:
            print(f"{target} is out of date: run python benchmarks/make_index.py", file=sys.stderr)
            return 1
        return 0
    target.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
