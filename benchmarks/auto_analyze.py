"""Analyse auto_study JSON lines: what each generator and each ground-truth-free score buys.

For every pool of hypotheses and every selection rule: mean coarse error of the selected hypothesis,
failures (> 50 x 1e-3), and the oracle (best hypothesis by ground truth) for comparison.

    python benchmarks/auto_analyze.py benchmarks/results/auto_study_r1.jsonl [--pairs all|intra|cross|A|B]
"""

import argparse
import json

import numpy as np
from auto_common import subject

ap = argparse.ArgumentParser()
ap.add_argument("files", nargs="+")
ap.add_argument("--pairs", default="all")
ap.add_argument("--rules", default="")
ap.add_argument("--pools", default="")
ap.add_argument("--show-failures", action="store_true")
ap.add_argument("--hamming", type=int, default=None,
                help="prior pools: only sign vectors within this Hamming distance of the plain fit's signs")
args = ap.parse_args()
FIT_SIGNS = {}
if args.hamming is not None:
    from auto_common import RESULTS

    FIT_SIGNS = json.loads((RESULTS / "auto_fit_signs.json").read_text())
recs = [json.loads(line) for f in args.files for line in open(f)]
if args.pairs == "intra":
    recs = [r for r in recs if not r["cross"]]
elif args.pairs == "cross":
    recs = [r for r in recs if r["cross"]]
elif args.pairs in ("A", "B"):
    recs = [r for r in recs if subject(r["pair"][0]) % 2 == (0 if args.pairs == "A" else 1)]

POOLS = {
    "fit": lambda h: h["kind"] == "fit",
    "fits3": lambda h: h["kind"].startswith("fit"),
    "prior": lambda h: h["kind"] == "prior",
    "prior+fit": lambda h: h["kind"] in ("prior", "fit"),
    "prior+fits3": lambda h: h["kind"] == "prior" or h["kind"].startswith("fit"),
    "prior_noorient": lambda h: h["kind"] == "prior_noorient",
    "both_priors": lambda h: h["kind"].startswith("prior"),
    "all": lambda h: True,
}


def z(vals):
    v = np.asarray(vals, float)
    s = v.std()
    return (v - np.median(v)) / (s if s > 0 else 1.0)


def rule_value(name, hs):
    """Lower is better."""
    g = lambda key: np.array([h[key] for h in hs], float)  # noqa: E731
    if name in hs[0]:
        v = g(name)
        return -v if name in ("orientation", "coverage") else v
    if name == "dist+orient":
        return g("distortion") + 0.1 * np.maximum(0, 0.5 - g("orientation"))
    if name == "desc*dist":
        return g("descriptor") * g("distortion")
    if name == "Eorient_ratio":
        return g("E_orient") / g("E_orient_flip")
    if name.startswith("gate"):  # gate0.6:key: min key among orientation >= 0.6 (all if none)
        thr, key = name[4:].split(":", 1)
        v = rule_value(key, hs).astype(float)
        ok = g("orientation") >= float(thr)
        return np.where(ok, v, np.inf) if ok.any() else v
    if name.startswith("w:"):  # w:key=weight,key=weight  (sum of weight * value / median over the pool)
        total = 0.0
        for item in name[2:].split(","):
            key, w = item.split("=")
            v = g(key)
            if key in ("orientation", "coverage"):
                v = 1.0 - v
            total = total + float(w) * v / max(np.median(np.abs(v)), 1e-12)
        return total
    if name.startswith("rank:"):
        total = 0.0
        for key in name[5:].split(","):
            v = g(key)
            if key in ("orientation", "coverage"):
                v = -v
            total = total + np.argsort(np.argsort(v))
        return total
    raise KeyError(name)


rules = args.rules.split(";") if args.rules else [
    "distortion", "descriptor", "orientation", "coverage", "cycle", "laplacian", "embedding",
    "E_desc", "E_comm", "E_orient", "E_lap", "E0_desc", "E0_comm", "E0_orient", "Eorient_ratio", "desc*dist",
    "rank:distortion,descriptor", "rank:distortion,descriptor,E_orient", "rank:descriptor,E_orient",
    "w:distortion=1,descriptor=1", "w:distortion=1,descriptor=1,E_orient=1",
]
pools = args.pools.split(",") if args.pools else list(POOLS)
print(f"{len(recs)} pairs ({sum(r['cross'] for r in recs)} cross-subject); coarse errors x1e-3")
print(f"{'pool':<16} {'rule':<44} {'mean':>6} {'>50':>4} {'oracle':>7} {'o>50':>5} {'hit':>4}")
for pool in pools:
    for rule in rules:
        sel, orc, hit = [], [], 0
        fails = []
        for r in recs:
            hs = [h for h in r["hyps"] if POOLS[pool](h)]
            if args.hamming is not None:
                ref = np.array(FIT_SIGNS[f"{r['pair'][0]}-{r['pair'][1]}"])
                hs = [h for h in hs if h["signs"] is None or (np.array(h["signs"]) != ref).sum() <= args.hamming]
            if not hs:
                continue
            v = rule_value(rule, hs)
            chosen = hs[int(np.argmin(v))]
            best = min(h["e1"] for h in hs)
            sel.append(chosen["e1"])
            orc.append(best)
            hit += chosen["e1"] <= best + 0.005
            if chosen["e1"] > 0.05:
                fails.append((r["pair"], round(chosen["e1"] * 1e3), round(chosen["sym1"] * 1e3), round(best * 1e3)))
        if not sel:
            continue
        sel, orc = np.array(sel), np.array(orc)
        print(f"{pool:<16} {rule:<44} {sel.mean() * 1e3:6.1f} {(sel > 0.05).sum():4d} {orc.mean() * 1e3:7.1f} "
              f"{(orc > 0.05).sum():5d} {hit:4d}")
        if args.show_failures and fails:
            print("      failures (pair, err, sym err, oracle):", fails)
