"""Issue 16, round 9: tables of the coarse-refinement variants recorded by auto_coarse_variants.py.

Per variant: the mean coarse error of the selection, pairs above 50, failures repaired (+) and
right pairs broken (−) against ``nn`` (the product's coarse ZoomOut), pairs with at least one right
candidate (e ≤ 50) among the 33, the mean best candidate error, the mean number of right
candidates, the stage-1 first candidate's failures and the median coarse-stage time per pair.
``--split`` also gives the table for the recorded failures and successes separately
(``--fails N``: the first N records are the failures).

    python benchmarks/auto_coarse_report.py results/auto_coarse_variants.jsonl [--fails 35]
    python benchmarks/auto_coarse_report.py results/auto_coarse_sink_e02.jsonl results/auto_coarse_sink_e1.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np

FAIL = 0.05


def table(recs: list[dict], variants: list[str], title: str) -> str:
    """A markdown table of the variants on ``recs``."""
    lines = [f"**{title}** ({len(recs)} pairs)", "",
             "| variant | mean selected | > 50 | + / − vs nn | any right | mean best | mean # right "
             "| stage-1 first > 50 | coarse s (median) |", "|---|---|---|---|---|---|---|---|---|"]
    for v in variants:
        rs = [r for r in recs if v in r]
        if not rs:
            continue
        sel = np.array([r[v]["e_sel"] for r in rs])
        base = np.array([r["nn"]["e_sel"] for r in rs])
        rep = int(((base > FAIL) & (sel <= FAIL)).sum())
        brk = int(((base <= FAIL) & (sel > FAIL)).sum())
        best = np.array([min(r[v]["e"]) for r in rs])
        nright = np.array([sum(e <= FAIL for e in r[v]["e"]) for r in rs])
        first = np.array([r[v]["e"][r[v]["first"]] for r in rs])
        t = np.median([r[v]["times"]["coarse"] for r in rs])
        lines.append(f"| {v} | {sel.mean() * 1e3:.1f} | {(sel > FAIL).sum()} | +{rep} −{brk} | "
                     f"{(best <= FAIL).sum()} | {best.mean() * 1e3:.1f} | {nright.mean():.1f} | "
                     f"{(first > FAIL).sum()} | {t:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--fails", type=int, default=0, help="the first N records are the recorded failures")
    ap.add_argument("--pairs", action="store_true", help="also list the pairs whose selection changes")
    args = ap.parse_args()
    # several files: records of the same pair are merged (variants of one file beside another's),
    # a variant name that recurs is suffixed with its file's position
    merged: dict[tuple, dict] = {}
    for n, p in enumerate(args.paths):
        for x in open(p):
            if x.strip():
                r = json.loads(x)
                rec = merged.setdefault(tuple(r["pair"]), {"pair": r["pair"]})
                for k, v in r.items():
                    if isinstance(v, dict):
                        rec[k if k not in rec else f"{k}#{n}"] = v
    recs = list(merged.values())
    variants = list(dict.fromkeys(k for r in recs for k in r if isinstance(r[k], dict)))
    print(table(recs, variants, "all"))
    if args.fails:
        print(table(recs[: args.fails], variants, "recorded failures"))
        print(table(recs[args.fails:], variants, "recorded successes"))
    if args.pairs:
        for r in recs:
            row = " ".join(f"{v} {r[v]['e_sel'] * 1e3:.0f}/{min(r[v]['e']) * 1e3:.0f}" for v in variants if v in r)
            flag = {v: r[v]["e_sel"] > FAIL for v in variants if v in r}
            if len(set(flag.values())) > 1:
                print(f"{r['pair'][0]}-{r['pair'][1]}: {row}")


if __name__ == "__main__":
    main()
