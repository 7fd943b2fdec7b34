"""Replay escalation rules on a record of ``auto_escalation_sources.py`` (or of ``auto_escalation_fresh.py``).

A rule is a set of sources (``next`` = next distinct candidates, ``reverse`` = the target->source search's
finalists inverted, ``hks`` = the search on an HKS fit), a threshold ``t_low`` and a margin: on a pair
whose kept map's confidence is below ``t_low``, the most confident map among the kept one and the
sources' maps wins, an extra map only when it is more confident than the kept one by more than the
margin. Above ``t_low`` the kept map stays. Prints, per rule, failures (> 50) before/after, repaired /
broken, the mean over the record's pairs and how many pairs escalate; ``--pairs`` lists the changes.

    python benchmarks/auto_escalation_sources_report.py results/auto12/auto_esc_sources.jsonl
"""

from __future__ import annotations

import argparse
import itertools
import json

import numpy as np
from auto_common import RESULTS

FAIL = 0.05
SOURCES = ("next", "reverse", "hks")


def choose(rec: dict, sources: tuple[str, ...], t_low: float, margin: float, n_next: int = 4,
           n_reverse: int = 3) -> dict:
    """The map the rule keeps on one record (a probe dict with ``conf``, ``e``, ``s``)."""
    kept = rec["kept"]
    if kept["conf"] >= t_low:
        return kept
    pool = []
    for s in sources:
        maps = rec.get(s, [])
        pool += maps[:n_next] if s == "next" else maps[:n_reverse] if s == "reverse" else maps
    best = kept
    for p in pool:  # ties: the earlier
        if p["conf"] > best["conf"] + (margin if best is kept else 0.0) and p["conf"] > kept["conf"] + margin:
            best = p
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("record")
    ap.add_argument("--t-low", default="0.6,0.62,0.65,0.68,0.7,0.72")
    ap.add_argument("--margins", default="0,0.03,0.05")
    ap.add_argument("--pairs", help="list the changes of this rule, e.g. 'reverse+hks 0.65 0'")
    args = ap.parse_args()
    path = RESULTS / args.record if "/" not in args.record else args.record
    recs = [json.loads(x) for x in open(path) if x.strip()]
    base = np.array([r["kept"]["e"] for r in recs])
    print(f"{len(recs)} pairs; kept maps: {int((base > FAIL).sum())} failures, mean {base.mean() * 1e3:.1f}\n")
    # which sources ever hold a right map more confident than the kept wrong one
    for s in SOURCES:
        holds = sum(any(p["e"] <= FAIL for p in r.get(s, [])) for r in recs if r["kept"]["e"] > FAIL)
        above = sum(any(p["e"] <= FAIL and p["conf"] > r["kept"]["conf"] for p in r.get(s, []))
                    for r in recs if r["kept"]["e"] > FAIL)
        wrong_above = sum(any(p["e"] > FAIL and p["conf"] > r["kept"]["conf"] for p in r.get(s, []))
                          for r in recs if r["kept"]["e"] <= FAIL)
        print(f"- {s}: a right map on {holds} of {int((base > FAIL).sum())} failures, more confident than the kept "
              f"one on {above}; a wrong map more confident than a right kept one on {wrong_above} of "
              f"{int((base <= FAIL).sum())}")
    print("\n| sources | t_low | margin | escalate | > 50 | + / − | mean |")
    print("|---|---|---|---|---|---|---|")
    combos = [c for n in range(1, 4) for c in itertools.combinations(SOURCES, n)]
    for combo, t, m in itertools.product(combos, [float(x) for x in args.t_low.split(",")],
                                         [float(x) for x in args.margins.split(",")]):
        e = np.array([choose(r, combo, t, m)["e"] for r in recs])
        esc = sum(r["kept"]["conf"] < t for r in recs)
        plus, minus = int(((base > FAIL) & (e <= FAIL)).sum()), int(((base <= FAIL) & (e > FAIL)).sum())
        print(f"| {'+'.join(combo)} | {t:g} | {m:g} | {esc} | {int((e > FAIL).sum())} | +{plus} −{minus} | "
              f"{e.mean() * 1e3:.1f} |")
    if args.pairs:
        combo, t, m = args.pairs.split()
        print(f"\nchanges of {args.pairs}:\n")
        for r in recs:
            c = choose(r, tuple(combo.split("+")), float(t), float(m))
            if c is not r["kept"]:
                k = r["kept"]
                print(f"- {r['pair'][0]}-{r['pair'][1]}: {k['e'] * 1e3:.0f} ({k['conf']:.3f}) -> "
                      f"{c['e'] * 1e3:.0f} ({c['conf']:.3f})")


if __name__ == "__main__":
    main()
