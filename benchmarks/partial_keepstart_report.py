"""The keep-start rule of partial IFM (``partial_keep_start``) against its gap, over several record files.

Reads the ``default`` records of ``partial_refine_study.py --scores default`` (the product's IFM
without the rule, every state scored), one per cut (the first file that has a cut wins), and prints
for each gap the mean error on the kept part when the start replaces the final map whose distortion
exceeds the start's by more than the gap (:func:`corrkit.partial_refine.keep_better_start`), by the
number of landmarks left on the cut.

    python benchmarks/partial_keepstart_report.py benchmarks/results/partial_refine_train.jsonl \\
        benchmarks/results/partial_keepstart_train_lm2.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

GAPS = (0.02, 0.03, 0.04, 0.05, 0.06, 0.08, float("inf"))


def load(paths: list[str]) -> list[dict]:
    """The scored default records, one per (cut kind, source, target)."""
    seen, out = set(), []
    for path in paths:
        for line in Path(path).read_text().splitlines():
            r = json.loads(line)
            key = (r.get("cut", "plane"), r["source"], r["target"])
            if r.get("variant") != "default" or r.get("start_score") is None or key in seen:
                continue
            seen.add(key)
            out.append(r)
    return out


def table(recs: list[dict]) -> None:
    """Markdown rows: gap, mean error per landmark count and overall, results replaced (right / wrong)."""
    counts = sorted({r["landmarks"] for r in recs})
    head = " | ".join(f"{c} landmarks ({sum(r['landmarks'] == c for r in recs)})" for c in counts)
    print(f"| gap | all ({len(recs)}) | {head} | replaced (better / worse than the result) |")
    print("|---" * (3 + len(counts)) + "|")
    for gap in GAPS:
        errs, better, worse = [], 0, 0
        for r in recs:
            keep = r["states"][-1]["score"] - r["start_score"] > gap
            errs.append(r["start_error"] if keep else r["mean"])
            if keep:
                better += r["start_error"] < r["mean"]
                worse += r["start_error"] >= r["mean"]
        errs = np.array(errs)
        lm = np.array([r["landmarks"] for r in recs])
        cells = " | ".join(f"{1000 * errs[lm == c].mean():.1f}" for c in counts)
        name = "off" if gap == float("inf") else f"{gap}"
        print(f"| {name} | {1000 * errs.mean():.1f} | {cells} | {better + worse} ({better} / {worse}) |")
    print("\nper cut (start error, result, distortion gap):")
    for r in sorted(recs, key=lambda r: r["states"][-1]["score"] - r["start_score"], reverse=True)[:12]:
        g = r["states"][-1]["score"] - r["start_score"]
        print(f"  {r['source']:02d}->{r['target']:02d} lm {r['landmarks']} start {1000 * r['start_error']:5.1f} "
              f"result {1000 * r['mean']:5.1f} gap {g:.3f}")


def main() -> None:
    table(load(sys.argv[1:]))


if __name__ == "__main__":
    main()
