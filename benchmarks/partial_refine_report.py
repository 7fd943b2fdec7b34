"""Tables of ``partial_refine_study.py`` records: each variant against the default, and rules that keep
the best state by the ground-truth-free score (errors x 1000, kept part).

    python benchmarks/partial_refine_report.py benchmarks/results/partial_refine_train.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def variants_table(rows: list[dict]) -> None:
    """Mean error per variant over the cuts where the default and it both ran; splits by landmarks."""
    by = {}
    for r in rows:
        by.setdefault(r["variant"], {})[(r["source"], r["target"])] = r
    base = by.get("default", {})
    print("| variant | cuts | error | default on them | 2 landmarks | 3 | 4 | median | better / worse by > 0.5 | "
          "ratio error start -> end | s (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, recs in by.items():
        keys = [k for k in recs if k in base]
        if not keys:
            continue
        e = np.array([recs[k]["mean"] for k in keys]) * 1000
        d = np.array([base[k]["mean"] for k in keys]) * 1000
        lm = np.array([recs[k]["landmarks"] for k in keys])
        split = [f"{e[lm == n].mean():.1f} ({(lm == n).sum()})" if (lm == n).any() else "" for n in (2, 3, 4)]
        frac = np.array([recs[k]["fraction"] for k in keys])
        r0 = np.abs(np.array([recs[k]["ratio_start"] for k in keys]) - frac).mean()
        r1 = np.abs(np.array([recs[k]["ratio_end"] for k in keys]) - frac).mean()
        sec = np.median([recs[k]["seconds"] for k in keys])
        print(f"| {name} | {len(keys)} | {e.mean():.1f} | {d.mean():.1f} | {' | '.join(split)} | {np.median(e):.1f} | "
              f"{(e < d - 0.5).sum()} / {(e > d + 0.5).sum()} | {r0:.3f} -> {r1:.3f} | {sec:.1f} |")


def best_state_rules(rows: list[dict]) -> None:
    """Rules choosing among the start and the states of the scored (default) runs."""
    recs = [r for r in rows if r["variant"] == "default" and r.get("start_score") is not None]
    if not recs:
        return

    def val(s, w):
        return s["score"] + w * (1 - s["orient"])

    final = np.mean([r["mean"] for r in recs]) * 1000
    oracle = np.mean([min([r["start_error"]] + [s["error"] for s in r["states"]]) for r in recs]) * 1000
    worse = sum(r["mean"] > r["start_error"] for r in recs)
    print(f"\n{len(recs)} scored cuts: final {final:.1f}, oracle over start and states {oracle:.1f}; "
          f"the final is worse than the start on {worse}")
    print("| rule | error | changed cuts |")
    print("|---|---|---|")
    for w in (0.0, 0.02):
        for first in (0, 1):
            for margin in (0.0, 0.1):
                errs, changed = [], 0
                for r in recs:
                    start = {"error": r["start_error"], "score": r["start_score"], "orient": r["start_orient"]}
                    cands = ([start] if first == 0 else []) + r["states"]
                    last = r["states"][-1]
                    best = min(cands, key=lambda s: val(s, w))
                    pick = best if val(best, w) < (1 - margin) * val(last, w) else last
                    changed += pick is not last
                    errs.append(pick["error"])
                where = "start and states" if first == 0 else "states only"
                print(f"| least score, weight {w}, {where}, margin {margin} | {1000 * np.mean(errs):.1f} | {changed} |")
        for gap in (0.02, 0.03, 0.04):
            errs, changed = [], 0
            for r in recs:
                keep = val(r["states"][-1], w) - val({"score": r["start_score"], "orient": r["start_orient"]}, w) > gap
                changed += keep
                errs.append(r["start_error"] if keep else r["mean"])
            print(f"| the start when the final scores worse by > {gap}, weight {w} | {1000 * np.mean(errs):.1f} | "
                  f"{changed} |")


def main() -> None:
    rows = [json.loads(line) for line in Path(sys.argv[1]).read_text().splitlines()]
    variants_table(rows)
    best_state_rules(rows)


if __name__ == "__main__":
    main()
