"""The tables of docs/studies/clouds17.md from benchmarks/clouds17_mixed.py's records (round 17).

Per pair and direction: the start and final error (x 1e-3 sqrt(area), kept part) with the gate's
normals and with the PCA of 12, for each variant (``main``: no side terms with a cloud; ``side``:
this round's side terms), and the map ``choose`` keeps (the higher ``probe_confidence``; a tie: the
gate's). Then the means over the pairs both variants ran, the flips (error > 50) and the wins.

    python benchmarks/clouds17_report.py benchmarks/results/clouds17/mixed.jsonl
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

FLIP = 50.0


def load(path: str) -> dict:
    """``{(i, direction, variant): {normals: record}}`` of the successful records."""
    out: dict = defaultdict(dict)
    for line in Path(path).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            if "error" in r:
                out[(r["i"], r["direction"], r["variant"])][r["normals"]] = r
    return out


def kept(runs: dict) -> dict | None:
    """The record ``choose`` keeps (None unless both normals ran)."""
    if "gate" not in runs or "pca12" not in runs:
        return None
    return runs["pca12"] if runs["pca12"]["confidence"] > runs["gate"]["confidence"] else runs["gate"]


VARIANTS = ("main", "side", "nomirror")


def main(argv: list[str] | None = None) -> None:
    recs = load((argv or sys.argv[1:] or ["benchmarks/results/clouds17/mixed.jsonl"])[0])
    pairs = sorted({(i, d) for i, d, _v in recs})
    print("| pair | direction | landmarks | variant | gate: start / final (confidence) | PCA of 12: start / final "
          "(confidence) | choose keeps |")
    print("|---|---|---|---|---|---|---|")
    picks: dict = {}
    for i, d in pairs:
        for v in VARIANTS:
            runs = recs.get((i, d, v))
            if not runs:
                continue
            cells = [f"{runs[n]['start_error']:.1f} / {runs[n]['error']:.1f} ({runs[n]['confidence']:.3f})"
                     + (" mirror" if "mirror" in runs[n]["start"] else "") if n in runs else "–"
                     for n in ("gate", "pca12")]
            k = kept(runs) if "cloud" in d else runs.get("pca12")
            picks[(i, d, v)] = k
            lm = next(iter(runs.values()))["landmarks"]
            ks = "–" if k is None else f"{'gate' if k['normals'] == 'gate' else 'PCA of 12'} {k['error']:.1f}"
            print(f"| {i} → {i + 1} | {d} | {lm} | {v} | {cells[0]} | {cells[1]} | {ks} |")
    both = [(i, d) for i, d in pairs if "cloud" in d and all(picks.get((i, d, v)) is not None for v in VARIANTS)]
    if not both:
        return
    print(f"\nOn the {len(both)} mixed pairs every variant ran:\n")
    for v in VARIANTS:
        errs = [picks[(i, d, v)]["error"] for i, d in both]
        print(f"- {v}: choose's map, mean {sum(errs) / len(errs):.1f}, flips (> {FLIP:.0f}) "
              f"{sum(e > FLIP for e in errs)}")
        for n in ("gate", "pca12"):
            errs = [recs[(i, d, v)][n]["error"] for i, d in both]
            print(f"  - {n} alone: mean {sum(errs) / len(errs):.1f}, flips {sum(e > FLIP for e in errs)}")
    for v in VARIANTS[1:]:
        diff = [(i, d, picks[(i, d, "main")]["error"], picks[(i, d, v)]["error"]) for i, d in both]
        better = [x for x in diff if x[3] < x[2] - 5]
        worse = [x for x in diff if x[3] > x[2] + 5]
        print(f"- {v} against main (choose's map): better by > 5 on {len(better)} {better}, "
              f"worse by > 5 on {len(worse)} {worse}")


if __name__ == "__main__":
    main()
