"""Issue 16, round 9: the 190 test pairs with the two-sided coarse ZoomOut against the round-6 product.

Reads two ``auto_bench_test.py`` record files (their ``search`` configuration) and prints, per
method, mean, median and pairs above 50 (units 1e-3 sqrt(area)) over the pairs present in both,
split into within 80-89, within 90-99 and across; then the pairs above 50 in the new run with
their reason (``flip``: nearer the mirrored ground truth, else ``scrambled``) and the pairs whose
failure status changed. Reporting only: nothing is chosen here.

    python benchmarks/auto_test_compare.py results/auto9/auto_test190_bij.jsonl \\
        results/auto_twist_merged/auto_test190_twist.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np

FAIL = 0.05
GROUPS = {"all": lambda i, j: True, "within 80-89": lambda i, j: j < 90, "within 90-99": lambda i, j: i >= 90,
          "across": lambda i, j: i < 90 <= j}


def load(path: str) -> dict:
    """Pair -> the ``search`` configuration's record (the last one of a pair wins)."""
    out = {}
    for line in open(path):
        if line.strip():
            r = json.loads(line)
            if "search" in r["settings"]:
                out[tuple(r["pair"])] = r["settings"]["search"]
    return out


def reason(m: dict) -> str:
    """'ok', 'flip' or 'scrambled' of one method's record."""
    if m["mean"] <= FAIL:
        return "ok"
    return "flip" if m["sym_mean"] <= FAIL or m["sym_mean"] < m["mean"] / 2 else "scrambled"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("new")
    ap.add_argument("old")
    args = ap.parse_args()
    new, old = load(args.new), load(args.old)
    pairs = sorted(set(new) & set(old))
    methods = list(new[pairs[0]]["methods"])
    print(f"{len(pairs)} pairs in both files\n")
    print("| method | group | pairs | new mean | new median | new > 50 | old mean | old median | old > 50 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in methods:
        for g, f in GROUPS.items():
            ps = [p for p in pairs if f(*p)]
            if not ps:
                continue
            a = np.array([new[p]["methods"][m]["mean"] for p in ps]) * 1e3
            b = np.array([old[p]["methods"][m]["mean"] for p in ps]) * 1e3
            print(f"| {m} | {g} | {len(ps)} | {a.mean():.1f} | {np.median(a):.1f} | {(a > 50).sum()} | "
                  f"{b.mean():.1f} | {np.median(b):.1f} | {(b > 50).sum()} |")
    last = methods[-1]
    print(f"\n{last}: pairs above 50 in the new run")
    for p in pairs:
        m = new[p]["methods"][last]
        if m["mean"] > FAIL:
            before = old[p]["methods"][last]["mean"] * 1e3
            print(f"- {p[0]}-{p[1]}: {m['mean'] * 1e3:.1f} ({reason(m)}; old {before:.1f})")
    print(f"\n{last}: failure status changed (new / old)")
    for p in pairs:
        a, b = new[p]["methods"][last]["mean"], old[p]["methods"][last]["mean"]
        if (a > FAIL) != (b > FAIL):
            print(f"- {p[0]}-{p[1]}: {a * 1e3:.1f} / {b * 1e3:.1f}")
    t = [new[p]["timings"]["search"] for p in pairs]
    print(f"\nsearch stage per pair (wall, shared machine): median {np.median(t):.2f} s, max {max(t):.2f} s")


if __name__ == "__main__":
    main()
