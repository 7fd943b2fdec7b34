"""How right maps, swaps and scrambled maps distribute in confidence on the recorded training pairs.

Step 1 of round 12 (issue 16): the escalation is to trigger only when the map the confidence check
keeps is very unconfident. This replays the product's check (winner, and below 0.8 the more confident
of the first two refined maps) on every recorded training pair whose refined maps carry both the
``cheap`` confidence and the ground-truth error:

- ``auto10/auto_conf_fresh11.jsonl`` (300 fresh pairs, seed 11; finalists with ``ifm.cheap``);
- ``auto11/auto_fin3_fresh12.jsonl`` and ``auto_fin3_fresh13.jsonl`` (600 fresh pairs);
- ``auto10/auto_conf_records.jsonl`` (65 pairs, 35 of them recorded failures: a biased set, reported
  apart).

A kept map is *right* at error <= 50 (1e-3 sqrt(area)), a *swap* when wrong with mirrored error <= 150,
else *scrambled*. For each candidate threshold ``t_low`` the table gives how many kept maps of each kind
are below it (those pairs would escalate), and the confidence quantiles of each kind.

    python benchmarks/auto_escalation_records.py
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from auto_common import RESULTS

FAIL = 0.05
SWAP = 0.15
THRESHOLD = 0.8  # the product's CONFIDENCE_THRESHOLD


def kept_fresh11(rec: dict) -> tuple[float, float, float]:
    """(confidence, error, mirrored error) of the map the product keeps, from a round-10 record."""
    fin = [f for f in rec["finalists"] if "ifm" in f]
    best = fin[0]
    if best["ifm"]["cheap"] < THRESHOLD and len(fin) > 1 and fin[1]["ifm"]["cheap"] > best["ifm"]["cheap"]:
        best = fin[1]
    return best["ifm"]["cheap"], best["ifm"]["e"], best["ifm"]["s"]


def kept_fin3(rec: dict) -> tuple[float, float, float]:
    """The same from a round-11 record (``refined``/``confidence``/``probes``; rule 2)."""
    values = rec["confidence"][:2]
    k = 1 if len(values) > 1 and values[1] > values[0] else 0
    return values[k], rec["probes"][k]["e"], rec["probes"][k]["s"]


def kind(e: float, s: float) -> str:
    """right / swap / scrambled."""
    if e <= FAIL:
        return "right"
    return "swap" if s <= SWAP else "scrambled"


def load(name: str) -> list[dict]:
    """Records of a results file."""
    return [json.loads(x) for x in open(RESULTS / name) if x.strip()]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--thresholds", default="0.4,0.45,0.5,0.55,0.6,0.62,0.65,0.68,0.7")
    ap.add_argument("--list-below", type=float, default=0.7, help="list kept maps below this confidence")
    args = ap.parse_args()
    sets = {
        "fresh (900)": [(r["pair"], *kept_fresh11(r)) for r in load("auto10/auto_conf_fresh11.jsonl")]
        + [(r["pair"], *kept_fin3(r)) for f in ("auto11/auto_fin3_fresh12.jsonl", "auto11/auto_fin3_fresh13.jsonl")
           for r in load(f)],
        "recorded failures (65, biased)": [(r["pair"], *kept_fresh11(r))
                                           for r in load("auto10/auto_conf_records.jsonl")],
    }
    taus = [float(t) for t in args.thresholds.split(",")]
    for name, rows in sets.items():
        kinds = np.array([kind(e, s) for _, _, e, s in rows])
        conf = np.array([c for _, c, _, _ in rows])
        print(f"## {name}: {len(rows)} pairs, right {int((kinds == 'right').sum())}, swaps "
              f"{int((kinds == 'swap').sum())}, scrambled {int((kinds == 'scrambled').sum())}\n")
        print("| kind | n | min | 5 % | 25 % | median | max |")
        print("|---|---|---|---|---|---|---|")
        for k in ("right", "swap", "scrambled"):
            c = conf[kinds == k]
            if len(c):
                q = np.quantile(c, [0, 0.05, 0.25, 0.5, 1])
                print(f"| {k} | {len(c)} | " + " | ".join(f"{x:.3f}" for x in q) + " |")
        print("\n| t_low | escalate | right below | swaps below | scrambled below |")
        print("|---|---|---|---|---|")
        for t in taus:
            b = conf < t
            print(f"| {t:g} | {int(b.sum())} | {int((b & (kinds == 'right')).sum())} | "
                  f"{int((b & (kinds == 'swap')).sum())} | {int((b & (kinds == 'scrambled')).sum())} |")
        print(f"\nkept maps below {args.list_below}:\n")
        for (pair, c, e, s), k in sorted(zip(rows, kinds, strict=True), key=lambda x: x[0][1]):
            if c < args.list_below:
                print(f"- {pair[0]}-{pair[1]}: confidence {c:.3f}, error {e * 1e3:.0f}, mirrored {s * 1e3:.0f} ({k})")
        print()


if __name__ == "__main__":
    main()
