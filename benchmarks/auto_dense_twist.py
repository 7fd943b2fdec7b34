"""Issue 16 study: do the turns twist visibly with more samples? (training pairs only)

At the search's 500 samples the ankles and neck, where a turn must twist, hold a handful of
samples (auto_twist_scores.py, auto_turn_orientation.py). Here the best distinct coarse candidates
of the product's search are re-sampled on ``--samples`` (2000) farthest-point samples (their
k = 50 functional maps, adjoint nearest neighbour), and scored there by the filtered orientation
(auto_turn_orientation.filtered_reversal) and the twist (auto_twist_scores.twist_scores). Pairs:
the training turns and the right pairs whose second distinct candidate is a left-right swap, then
others. Errors ``e`` from results/auto_flip_scores.jsonl. One JSON line per pair; resumable.

    python benchmarks/auto_dense_twist.py OUT.jsonl [--samples 2000] [--top 5] [--limit N]
    python benchmarks/auto_dense_twist.py OUT.jsonl --report
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, open_resumable, pending_pairs
from auto_local_scores import VARIANT, study_pairs
from auto_turn_orientation import filtered_reversal
from auto_twist_scores import twist_scores

from corrkit.hypotheses import DescriptorFit, coarse_rank, distinct_best, search_hypotheses
from corrkit.sampled_pair import SampledPair
from corrkit.threads import blas_threads, set_thread_budget

FIRST = [(7, 23), (6, 79), (3, 15), (38, 69), (7, 46), (7, 60), (7, 8), (13, 42), (6, 68), (26, 69), (32, 66),
         (7, 79)]


def report(path: str) -> None:
    """Per pair: each finalist's error and scores; then how often the right one has the lowest score."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    keys = ("rev", "tw_p95", "tw_p99", "tw_f90", "tw_f135")
    wins = {k: [0, 0] for k in keys}
    for r in recs:
        f = r["finalists"]
        print(f"{r['pair']}: " + "; ".join(f"{x['e'] * 1e3:.0f}: " + " ".join(f"{k} {x[k]:.3g}" for k in keys)
                                           for x in f))
        right = [x for x in f if x["e"] <= 0.05]
        wrong = [x for x in f if x["e"] > 0.05 and x["s"] < x["e"] / 2]  # left-right swaps
        if right and wrong:
            for k in keys:
                wins[k][0] += min(x[k] for x in right) < min(x[k] for x in wrong)
                wins[k][1] += 1
    print("\npairs with a right finalist and a swap among the finalists: the right one scores lower on",
          ", ".join(f"{k} {a}/{n}" for k, (a, n) in wins.items()))
    e0 = np.array([r["finalists"][0]["e"] for r in recs])
    print(f"\n{len(recs)} pairs; the product (first finalist): mean {e0.mean() * 1e3:.1f}, "
          f"> 50: {int((e0 > 0.05).sum())}")
    print("| score | rule | mean | > 50 | + repaired − broken | changes |\n|---|---|---|---|---|---|")
    for key in keys:
        for rule, par in [("add", w) for w in (0.5, 1, 2, 4, 8)] + [("tie", t) for t in (0.05, 0.1, 0.2)]:
            e = np.array([r["finalists"][pick(r["finalists"], key, rule, par)]["e"] for r in recs])
            rep, brk = (e0 > 0.05) & (e <= 0.05), (e0 <= 0.05) & (e > 0.05)
            ch = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}->{b * 1e3:.0f}"
                  for r, a, b, x, y in zip(recs, e0, e, rep, brk, strict=True) if x or y]
            print(f"| `{key}` | {rule} {par} | {e.mean() * 1e3:.1f} | {int((e > 0.05).sum())} | +{int(rep.sum())} "
                  f"−{int(brk.sum())} | {'; '.join(ch)} |")


def pick(fin: list[dict], key: str, rule: str, par: float) -> int:
    """The finalist a rule selects: ``add w`` = lowest rank + w * score / median(score over the
    finalists); ``tie t`` = lowest score among the finalists within t of the best rank."""
    v = np.array([x["rank"] for x in fin])
    x = np.array([f[key] for f in fin])
    if rule == "add":
        return int(np.argmin(v + par * x / max(float(np.median(x)), 1e-12)))
    near = v <= v.min() * (1 + par)
    return int(np.argmin(np.where(near, x, np.inf)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--limit", type=int)
    ap.add_argument("--report", action="store_true")
    args = ap.parse_args()
    if args.report:
        report(args.out)
        return
    set_thread_budget(1)
    old = {tuple(r["pair"]): r for r in map(json.loads, open(RESULTS / "auto_flip_scores.jsonl")) if r}
    pairs = (FIRST + [p for p in study_pairs() if p not in FIRST])[: args.limit]
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        with blas_threads(1):
            _, cands, _ = search_hypotheses(M, N, DescriptorFit.build(M, N), VARIANT)
            dense = SampledPair.build(M, N, 50, args.samples, 0)
            rank = coarse_rank(cands)
            top = distinct_best(cands, args.top, rank)
            rows = []
            for t in top:
                q = dense.match(cands[t].C)
                rev, counted = filtered_reversal(dense, q)
                o = old[(i, j)]["candidates"][t]
                rows.append({"label": cands[t].label, "rank": float(rank[t]), "e": o["e"], "s": o["s"],
                             "rev": float(rev.sum() / counted.sum()),
                             **twist_scores(dense, q)})
        out.write(json.dumps({"pair": [i, j], "samples": args.samples, "finalists": rows}) + "\n")
        out.flush()
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} " + " ".join(f"{x['e'] * 1e3:.0f}:{x['tw_p99']:.0f}/{x['rev']:.2f}"
                                                         for x in rows)
              + f" ({time.perf_counter() - t0:.1f}s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
