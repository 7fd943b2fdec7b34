"""Tables of the round-14 plane-cut diagnosis (``plane14_diagnose.py`` records) and variants.

    python benchmarks/plane14_report.py benchmarks/results/plane14/diagnose_train.jsonl
    python benchmarks/plane14_report.py --variants benchmarks/results/plane14/variants_train.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def load(path: str) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def diagnosis(recs: list[dict]) -> str:
    out = [f"{len(recs)} training cuts", "",
           "| landmarks on the cut | cuts | start | result | median result | IFM better / worse than start | "
           "start kept | ratio used - kept fraction | read-off ratio - kept fraction |",
           "|---|---|---|---|---|---|---|---|---|"]
    groups = sorted({r["landmarks"] for r in recs})
    for g in [*groups, "all"]:
        rs = recs if g == "all" else [r for r in recs if r["landmarks"] == g]
        start = np.array([r["start"] for r in rs]) * 1000
        mean = np.array([r["mean"] for r in rs]) * 1000
        kept = sum(bool((r.get("start_check") or {}).get("kept_start")) for r in rs)
        ratio = np.array([(r["ratio"] or np.nan) - r["fraction"] for r in rs])
        read = np.array([(r["measured"] or np.nan) - r["fraction"] for r in rs])
        out.append(f"| {g} | {len(rs)} | {start.mean():.1f} | {mean.mean():.1f} | {np.median(mean):.1f} | "
                   f"{int((mean < start - 0.5).sum())} / {int((mean > start + 0.5).sum())} | {kept} | "
                   f"{np.nanmean(ratio):+.3f} (abs {np.nanmean(np.abs(ratio)):.3f}) | "
                   f"{np.nanmean(read):+.3f} (abs {np.nanmean(np.abs(read)):.3f}) |")
    for key, title in (("final", "result"), ("start_split", "start")):
        out += ["", f"Error of the {title} against the distance to the cut's boundary (sqrt(area); means over cuts)",
                "",
                "| band | part's mass | mean error | share of the error |", "|---|---|---|---|"]
        for b in range(len(recs[0][key]["bands"])):
            rows = [r[key]["bands"][b] for r in recs]
            lo, hi = rows[0]["lo"], rows[0]["hi"]
            out.append(f"| {lo:.2f}-{'' if hi is None else f'{hi:.2f}'} | {np.mean([x['mass'] for x in rows]):.3f} | "
                       f"{1000 * np.mean([x['mean'] for x in rows]):.1f} | {np.mean([x['share'] for x in rows]):.3f} |")
        bad = [r[key]["bad"] for r in recs]
        near = sum(1 for x in bad if x["largest_min_dist"] is not None and x["largest_min_dist"] < 0.05)
        out += ["", f"{title}: misplaced vertices (error > 0.1): mass {np.mean([x['mass'] for x in bad]):.3f}, "
                f"share of the error {np.mean([x['share'] for x in bad]):.3f}; the largest misplaced region: "
                f"mass {np.mean([x['largest'] for x in bad]):.3f} (max {np.max([x['largest'] for x in bad]):.3f}), "
                f"share {np.mean([x['largest_share'] for x in bad]):.3f}; it reaches the boundary band (< 0.05) "
                f"on {near} of {len(bad)} cuts"]
    out += ["", "Per cut (error x 1000; share of the error within 0.05 of the boundary; misplaced share)", "",
            "| cut | lm | kept | ratio | start | result | band share | misplaced share | largest region |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(recs, key=lambda r: -r["mean"]):
        f = r["final"]
        out.append(f"| {r['source']} -> {r['target']} | {r['landmarks']} | {r['fraction']:.2f} | "
                   f"{r['ratio'] or 0:.2f} | "
                   f"{1000 * r['start']:.1f} | {1000 * r['mean']:.1f} | {f['bands'][0]['share']:.2f} | "
                   f"{f['bad']['share']:.2f} | {f['bad']['largest']:.3f} |")
    return "\n".join(out)


def variants(recs: list[dict]) -> str:
    names = list(dict.fromkeys(r["variant"] for r in recs))
    by = {}
    for r in recs:
        by.setdefault((r["source"], r["target"]), {})[r["variant"]] = r
    cuts = [c for c, v in by.items() if all(n in v for n in names)]
    base = names[0]
    out = [f"{len(cuts)} cuts with every variant", "",
           "| variant | mean | 2 landmarks | 3+ landmarks | median | better / worse than " + base + " (> 0.5) |",
           "|---|---|---|---|---|---|"]
    for n in names:
        e = np.array([by[c][n]["mean"] for c in cuts]) * 1000
        b = np.array([by[c][base]["mean"] for c in cuts]) * 1000
        lm = np.array([by[c][base]["landmarks"] for c in cuts])
        out.append(f"| {n} | {e.mean():.1f} | {e[lm == 2].mean() if (lm == 2).any() else float('nan'):.1f} | "
                   f"{e[lm > 2].mean() if (lm > 2).any() else float('nan'):.1f} | {np.median(e):.1f} | "
                   f"{int((e < b - 0.5).sum())} / {int((e > b + 0.5).sum())} |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--variants", action="store_true")
    args = ap.parse_args(argv)
    recs = [r for p in args.paths for r in load(p)]
    print(variants(recs) if args.variants else diagnosis(recs))


if __name__ == "__main__":
    main()
