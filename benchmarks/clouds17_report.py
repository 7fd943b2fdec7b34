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


def main(argv: list[str] | None = None) -> None:
    recs = load((argv or sys.argv[1:] or ["benchmarks/results/clouds17/mixed.jsonl"])[0])
    pairs = sorted({(i, d) for i, d, _v in recs})
    print("| pair | direction | landmarks | variant | gate: start / final (confidence) | PCA of 12: start / final "
          "(confidence) | choose keeps |")
    print("|---|---|---|---|---|---|---|")
    both = []
    for i, d in pairs:
        row = {}
        for v in ("main", "side"):
            runs = recs.get((i, d, v))
            if not runs:
                continue
            cells = [f"{runs[n]['start_error']:.1f} / {runs[n]['error']:.1f} ({runs[n]['confidence']:.3f})"
                     if n in runs else "–" for n in ("gate", "pca12")]
            k = kept(runs)
            row[v] = k
            lm = next(iter(runs.values()))["landmarks"]
            ks = "–" if k is None else f"{'gate' if k['normals'] == 'gate' else 'PCA of 12'} {k['error']:.1f}"
            print(f"| {i} → {i + 1} | {d} | {lm} | {v} | {cells[0]} | {cells[1]} | {ks} |")
        if row.get("main") is not None and row.get("side") is not None:
            both.append((i, d, row["main"], row["side"]))
    if not both:
        return
    print()
    for v, col in (("main", 2), ("side", 3)):
        errs = [b[col]["error"] for b in both]
        flips = sum(e > FLIP for e in errs)
        print(f"- {v}: choose's map, mean {sum(errs) / len(errs):.1f} on {len(errs)} pairs, flips (> {FLIP:.0f}) {flips}")
    for n in ("gate", "pca12"):
        for v in ("main", "side"):
            errs = [recs[(i, d, v)][n]["error"] for i, d, *_ in both if n in recs[(i, d, v)]]
            if errs:
                print(f"- {v}, {n} alone: mean {sum(errs) / len(errs):.1f}, flips {sum(e > FLIP for e in errs)}")
    worse = [(i, d, m["error"], s["error"]) for i, d, m, s in both if s["error"] > m["error"] + 5]
    better = [(i, d, m["error"], s["error"]) for i, d, m, s in both if s["error"] < m["error"] - 5]
    print(f"- better by > 5: {len(better)} {better}; worse by > 5: {len(worse)} {worse}")


if __name__ == "__main__":
    main()
