"""Replay the confidence check with 1, 2 and 3 finalists on a record of ``auto_finalists3.py``.

Every rule is replayed from the same probes (the refined maps and their confidence values):

- ``1``: the winner of the twist re-ranking, no confidence check (the search of round 8);
- ``2``: the winner, and below the threshold the more confident of the first two (round 10's default);
- ``3``: below the threshold the most confident of the first three (the record's own choice).

``2m`` and ``3m`` are the same with a margin (``--margin``): a later finalist wins only when it is more
confident by more than the margin.

Prints a markdown table (mean, median, pairs above 50 in 1e-3 sqrt(area), repaired / broken against
``2``, pairs where the runner-up is refined, CPU seconds of the probes) and, with ``--pairs``, the
pairs where the rules disagree.

    python benchmarks/auto_finalists3_report.py results/auto11/auto_fin3_fresh12.jsonl --pairs
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from auto_common import RESULTS

FAIL = 0.05
SWAP = 0.15  # mirrored error at most this: a left-right swap


def choose(rec: dict, finalists: int, margin: float = 0.0) -> int:
    """Position (in ``rec["refined"]``) of the map the rule with ``finalists`` keeps (ties: the earlier).

    ``margin`` > 0: a later finalist replaces the one kept so far only when its confidence is higher by
    more than ``margin`` (a variant; the product's rule is ``margin=0``)."""
    values = rec["confidence"][: max(1, finalists)]
    best = 0
    for k in range(1, len(values) if finalists >= 2 else 1):
        if values[k] > values[best] + margin:
            best = k
    return best


def load(path: str) -> list[dict]:
    """The records of a JSON-lines file (a name in ``RESULTS`` or a path)."""
    p = RESULTS / path if "/" not in path else path
    return [json.loads(x) for x in open(p) if x.strip()]


def stats(errors: np.ndarray) -> str:
    """``mean | median | > 50`` in 1e-3 sqrt(area)."""
    return f"{errors.mean() * 1e3:.1f} | {np.median(errors) * 1e3:.1f} | {int((errors > FAIL).sum())}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("record")
    ap.add_argument("--pairs", action="store_true")
    ap.add_argument("--margin", type=float, default=0.05, help="the margin variant's margin (rows 2m and 3m)")
    args = ap.parse_args()
    recs = load(args.record)
    rules = {1: (1, 0.0), 2: (2, 0.0), 3: (3, 0.0), "2m": (2, args.margin), "3m": (3, args.margin)}
    pick = {n: [choose(r, *rules[n]) for r in recs] for n in rules}
    err = {n: np.array([r["probes"][k]["e"] for r, k in zip(recs, pick[n], strict=True)]) for n in rules}
    cross = np.array([r["cross"] for r in recs])
    rescue = np.array([r["rescue"] for r in recs])
    # a failure whose mirrored error is small is a left-right swap; the rest are scrambled maps
    swaps = {n: sum(r["probes"][k]["e"] > FAIL and r["probes"][k]["s"] <= SWAP
                    for r, k in zip(recs, pick[n], strict=True)) for n in rules}
    print(f"{len(recs)} pairs ({int(cross.sum())} across subjects); runner-up refined on {int(rescue.sum())}\n")
    print("| finalists | mean | median | > 50 | + / − vs 2 | mean, across | > 50, across | mean, within | > 50, within "
          "| failures: swaps / scrambled |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in rules:
        e = err[n]
        plus = int(((err[2] > FAIL) & (e <= FAIL)).sum())
        minus = int(((err[2] <= FAIL) & (e > FAIL)).sum())
        print(f"| {n} | {stats(e)} | +{plus} −{minus} | {e[cross].mean() * 1e3:.1f} | {int((e[cross] > FAIL).sum())}"
              f" | {e[~cross].mean() * 1e3:.1f} | {int((e[~cross] > FAIL).sum())} | {swaps[n]} / "
              f"{int((e > FAIL).sum()) - swaps[n]} |")
    cpu = [[p["cpu"] for p in r["probes"]] for r in recs]
    first = np.array([c[0] for c in cpu])
    second = np.array([c[1] for c, r in zip(cpu, recs, strict=True) if r["rescue"] and len(c) > 1])
    third = np.array([c[2] for c, r in zip(cpu, recs, strict=True) if r["rescue"] and len(c) > 2])
    search = np.array([r["search_cpu"] for r in recs])
    def med(x: np.ndarray) -> float:
        return float(np.median(x)) if len(x) else float("nan")

    print(f"\nCPU s (one thread, nice 5, shared machine): the search {med(search):.2f} median; "
          f"probe of the winner {med(first):.2f} median; on the {len(second)} rescue pairs the runner-up's "
          f"probe {med(second):.2f} and the third's {med(third):.2f} median")
    changed = [k for k in range(len(recs)) if pick[2][k] != pick[3][k]]
    print(f"\nthe choice differs between 2 and 3 finalists on {len(changed)} pairs")
    if args.pairs:
        print("\n| pair | cross | confidence (1st, 2nd, 3rd) | IFM* error (1st, 2nd, 3rd) | mirrored | 2 → 3 |")
        print("|---|---|---|---|---|---|")
        for k, r in enumerate(recs):
            if k not in changed and not any(err[n][k] > FAIL for n in (1, 2, 3)):
                continue
            cf = ", ".join(f"{v:.3f}" for v in r["confidence"])
            es = ", ".join(f"{p['e'] * 1e3:.0f}" for p in r["probes"])
            ss = ", ".join(f"{p['s'] * 1e3:.0f}" for p in r["probes"])
            print(f"| {r['pair'][0]}-{r['pair'][1]} | {'yes' if r['cross'] else 'no'} | {cf} | {es} | {ss} | "
                  f"{err[2][k] * 1e3:.0f} → {err[3][k] * 1e3:.0f} |")


if __name__ == "__main__":
    main()
