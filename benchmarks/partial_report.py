"""Tables of the partial-shape benchmark (issue 14), for docs/studies/point_clouds.md.

Partial-aware IFM on partial targets, test pairs: with the branched start hypotheses (the default
since round 15, ``plane15/partial_test_plane.jsonl``, holes ``plane15/partial_test_holes.jsonl``),
with the band along the cut re-matched (the default of round 14, ``plane14/partial_test_plane.jsonl``, holes
``plane14/partial_test_holes.jsonl``), with the start kept when IFM's result is clearly
more distorted (round 13's default, ``partial_test_v6.jsonl``, plane cuts), with the refined start hypotheses (before,
``partial_test_v5.jsonl``, holes ``partial_test_holes_v5.jsonl``), with the grown anchors (before,
``partial_test_v4.jsonl``, holes ``partial_test_holes_v4.jsonl``), from the landmarks alone
(``partial_test_v3.jsonl``, holes ``partial_test_holes.jsonl``), and ignoring partiality (the
earlier ``partial_test.jsonl``, holes ``partial_test_holes.jsonl``). Each table is over the pairs
all its rows share; the full-shape reference is the ``mesh`` rows of ``point_clouds_test.jsonl``.
The older tables (ZoomOut, partial sources) are printed by ``point_clouds_report.partial_tables``.

    python benchmarks/partial_report.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from point_clouds_report import _rows, partial_tables  # noqa: E402


def _pairs(rows: list[dict], run: str) -> dict[tuple[int, int], dict]:
    return {(r["source"], r["target"]): r for r in rows if r["run"] == run}


def comparison(runs: dict[str, dict], full: list[dict]) -> str:
    """One row per named run (``{name: {pair: record}}``) over the pairs they share."""
    mesh = {(r["source"], r["target"]): r for r in full if r["variant"] == "mesh"}
    keys = sorted(set.intersection(*(set(d) for d in runs.values())) & set(mesh))
    if not keys:
        return "(no shared pairs)\n"
    ref = np.array([mesh[p]["mean"] for p in keys]) * 1000
    first = next(iter(runs.values()))
    lms = np.array([first[p]["landmarks"] for p in keys])
    no87 = np.array([87 not in p for p in keys])
    out = [f"{len(keys)} pairs; full-shape IFM on them: {ref.mean():.1f}.\n",
           "| method | error on the kept part | / full | median / full, per pair | pairs within 1.5x own full | "
           f"pairs under {1.5 * ref.mean():.1f} | median pair | "
           + " | ".join(f"{n} landmarks ({(lms == n).sum()})" for n in sorted(set(lms)))
           + f" | without shape 87 ({no87.sum()}) | match s |",
           "|---|---|---|---|---|---|---|" + "---|" * len(set(lms)) + "---|---|"]
    for name, d in runs.items():
        e = np.array([d[p]["mean"] for p in keys]) * 1000
        by_lm = " | ".join(f"{e[lms == n].mean():.1f}" for n in sorted(set(lms)))
        within = int((e <= 1.5 * ref).sum())
        under = int((e <= 1.5 * ref.mean()).sum())
        s = np.median([d[p]["match_s"] for p in keys])
        ratio = e.mean() / ref.mean()
        out.append(f"| {name} | {e.mean():.1f} | {ratio:.2f} | {np.median(e / ref):.2f} | "
                   f"{within} of {len(keys)} | {under} | {np.median(e):.1f} | {by_lm} | {e[no87].mean():.1f} | "
                   f"{s:.1f} |")
    return "\n".join(out) + "\n\n"


def main() -> None:
    full = _rows("point_clouds_test.jsonl")
    v4, v3, old = _rows("partial_test_v4.jsonl"), _rows("partial_test_v3.jsonl"), _rows("partial_test.jsonl")
    v5, h5 = _rows("partial_test_v5.jsonl"), _rows("partial_test_holes_v5.jsonl")
    v6 = _rows("partial_test_v6.jsonl")
    p14, h14 = _rows("plane14/partial_test_plane.jsonl"), _rows("plane14/partial_test_holes.jsonl")
    p15, h15 = _rows("plane15/partial_test_plane.jsonl"), _rows("plane15/partial_test_holes.jsonl")
    for title, now, before in (("plane cuts", p15, p14), ("hole cuts", h15, h14)):
        if now:
            sys.stdout.write(f"## Partial targets, {title}, the branched start (round 15)\n\n" + comparison({
                "IFM partial-aware, branched start hypotheses (default)": _pairs(now, "target:ifm:auto"),
                "IFM partial-aware, band along the cut re-matched (before)": _pairs(before, "target:ifm:auto"),
            }, full))
    if p14:
        sys.stdout.write("## Partial targets, plane cuts, the band along the cut re-matched (round 14)\n\n"
                         + comparison({
                             "IFM partial-aware, band along the cut re-matched (default)":
                                 _pairs(p14, "target:ifm:auto"),
                             "IFM partial-aware, start kept when clearly less distorted (before)":
                                 _pairs(v6, "target:ifm:auto"),
                         }, full))
    if h14:
        sys.stdout.write("## Partial targets, hole cuts, the band along the cut re-matched (round 14)\n\n"
                         + comparison({
                             "IFM partial-aware, band along the cut re-matched (default)":
                                 _pairs(h14, "target:ifm:auto"),
                             "IFM partial-aware, start kept when clearly less distorted (before)":
                                 _pairs(_rows("partial_test_holes_v6.jsonl"), "target:ifm:auto"),
                         }, full))
    if v6:
        sys.stdout.write("## Partial targets, plane cuts, the start kept when IFM's result is more distorted\n\n"
                         + comparison({
                             "IFM partial-aware, start kept when clearly less distorted (default)":
                                 _pairs(v6, "target:ifm:auto"),
                             "IFM partial-aware, refined start hypotheses (before)": _pairs(v5, "target:ifm:auto"),
                         }, full))
    h6 = _rows("partial_test_holes_v6.jsonl")
    if h6:
        sys.stdout.write("## Partial targets, hole cuts, the start kept when IFM's result is more distorted\n\n"
                         + comparison({
                             "IFM partial-aware, start kept when clearly less distorted (default)":
                                 _pairs(h6, "target:ifm:auto"),
                             "IFM partial-aware, refined start hypotheses (before)": _pairs(h5, "target:ifm:auto"),
                         }, full))
    if v5:
        sys.stdout.write("## Partial targets, plane cuts, start hypotheses\n\n" + comparison({
            "IFM partial-aware, refined start hypotheses (default)": _pairs(v5, "target:ifm:auto"),
            "IFM partial-aware, grown anchors (before)": _pairs(v4, "target:ifm:auto"),
        }, full))
    if h5:
        h4 = _rows("partial_test_holes_v4.jsonl")
        sys.stdout.write("## Partial targets, hole cuts, start hypotheses\n\n" + comparison({
            "IFM partial-aware, refined start hypotheses (default)": _pairs(h5, "target:ifm:auto"),
            "IFM partial-aware, grown anchors (before)": _pairs(h4, "target:ifm:auto"),
        }, full))
    sys.stdout.write("## Partial targets, plane cuts\n\n" + comparison({
        "IFM partial-aware, grown anchors (default)": _pairs(v4, "target:ifm:auto"),
        "IFM partial-aware, landmarks alone (before)": _pairs(v3, "target:ifm:auto"),
    }, full))
    sys.stdout.write("## Partial targets, plane cuts, with the runs ignoring partiality\n\n" + comparison({
        "IFM partial-aware, grown anchors (default)": _pairs(v4, "target:ifm:auto"),
        "IFM ignoring partiality": _pairs(old, "target:ifm:off"),
        "ZoomOut ignoring partiality": _pairs(old, "target:zoomout:off"),
    }, full))
    h4, h3 = _rows("partial_test_holes_v4.jsonl"), _rows("partial_test_holes.jsonl")
    if h4 and h3:
        sys.stdout.write("## Partial targets, hole cuts (3 geodesic balls)\n\n" + comparison({
            "IFM partial-aware, grown anchors (default)": _pairs(h4, "target:ifm:auto"),
            "IFM partial-aware, landmarks alone (before)": _pairs(h3, "target:ifm:auto"),
            "IFM ignoring partiality": _pairs(h3, "target:ifm:off"),
        }, full))
    if _pairs(v4, "target:zoomout:auto"):
        sys.stdout.write("## Partial targets, plane cuts, ZoomOut\n\n" + comparison({
            "ZoomOut partial-aware, grown anchors (default)": _pairs(v4, "target:zoomout:auto"),
            "ZoomOut partial-aware, landmarks alone (before)": _pairs(v3, "target:zoomout:auto"),
        }, full))
    sources = _pairs(v4, "source:ifm:auto")
    if sources:
        before = _pairs(v3, "source:ifm:auto")
        shared = sorted(set(sources) & set(before))
        for name, d in (("grown anchors", sources), ("landmarks alone", before)):
            sys.stdout.write(f"## Partial sources, {name} (the pairs both ran)\n\n"
                             + partial_tables([d[p] for p in shared], full))


if __name__ == "__main__":
    main()
