"""Issue 16 study: the coarse stage's final basis size ``SEARCH_K_END`` on all 120 training pairs.

``SEARCH_K_END = 50`` was chosen on 14 within-subject pairs (auto_study2.py); the turns are all
cross-subject. For every training pair (auto_local_scores.study_pairs), the product's search
(corrkit.hypotheses.search_hypotheses, every other default kept) is run with ``k_end`` = 40 and 60
and its selection's coarse error measured on every 5th ground-truth line (auto_common.Scorer);
``k_end = 50`` is the product: its selections are those recorded by auto_local_scores.py
(results/auto_local_scores.jsonl, the current rule) on the errors of results/auto_flip_scores.jsonl. (A record's own
``k50`` field is the selection stored in auto_flip_scores.jsonl, made before the WKS band tie-break;
the report replaces it.) Also
recorded: the error of the best candidate (oracle) at each size. One JSON line per pair; resumable.

    python benchmarks/auto_kend.py OUT.jsonl [--limit N]
    python benchmarks/auto_kend.py OUT.jsonl --report
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from types import SimpleNamespace

import numpy as np
from auto_common import RESULTS, Scorer, open_resumable, pending_pairs, subject
from auto_local_scores import VARIANT, study_pairs

from corrkit.hypotheses import DescriptorFit, search_hypotheses
from corrkit.threads import blas_threads, set_thread_budget

SIZES = (40, 60)


def report(path: str) -> None:
    """Mean, pairs above 50, repairs and breaks against k_end = 50, overall and across subjects."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    # k_end = 50 as the product selects today (with the WKS band tie-break, which auto_flip_scores.jsonl
    # predates): the selections recorded by auto_local_scores.py on the same candidates
    now = {tuple(r["pair"]): r for r in map(json.loads, open(RESULTS / "auto_local_scores.jsonl"))}
    for r in recs:
        c = now[tuple(r["pair"])]
        r["k50"] = {"e": c["candidates"][c["selected"]]["e"], "oracle": min(x["e"] for x in c["candidates"])}
    print(f"{len(recs)} training pairs ({sum(r['cross'] for r in recs)} across subjects)\n")
    print("| k_end | pairs | mean | > 50 | + repaired − broken (vs 50) | oracle mean | oracle > 50 | changes |")
    print("|---|---|---|---|---|---|---|---|")
    for sub, name in ((recs, "all"), ([r for r in recs if r["cross"]], "across")):
        e50 = np.array([r["k50"]["e"] for r in sub])
        for k in (40, 50, 60):
            e = np.array([r[f"k{k}"]["e"] for r in sub])
            o = np.array([r[f"k{k}"]["oracle"] for r in sub])
            rep, brk = (e50 > 0.05) & (e <= 0.05), (e50 <= 0.05) & (e > 0.05)
            ch = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}->{b * 1e3:.0f}"
                  for r, a, b, x, y in zip(sub, e50, e, rep, brk, strict=True) if x or y]
            print(f"| {k} | {name} {len(sub)} | {e.mean() * 1e3:.1f} | {int((e > 0.05).sum())} | +{int(rep.sum())} "
                  f"−{int(brk.sum())} | {o.mean() * 1e3:.1f} | {int((o > 0.05).sum())} | {'; '.join(ch)} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--report", action="store_true")
    args = ap.parse_args()
    if args.report:
        report(args.out)
        return
    set_thread_budget(1)
    old = {tuple(r["pair"]): r for r in map(json.loads, open(RESULTS / "auto_flip_scores.jsonl")) if r}
    pairs = study_pairs(args.limit)
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        sc = Scorer(i, j)
        o = old[(i, j)]
        rec = {"pair": [i, j], "cross": subject(i) != subject(j),
               "k50": {"e": o["candidates"][o["selected"]]["e"], "oracle": min(c["e"] for c in o["candidates"]),
                       "label": o["candidates"][o["selected"]]["label"]}}
        with blas_threads(1):
            fit = DescriptorFit.build(M, N)
            for k in SIZES:
                best, cands, _ = search_hypotheses(M, N, fit, VARIANT, k_end=k)
                errs: dict[bytes, float] = {}
                for c in cands:
                    key = c.q.tobytes()
                    if key not in errs:
                        errs[key] = sc.lines_error(SimpleNamespace(source=M, target=N), c.C, 5)[0]
                rec[f"k{k}"] = {"e": errs[cands[best].q.tobytes()], "oracle": min(errs.values()),
                                "label": cands[best].label}
        out.write(json.dumps(rec) + "\n")
        out.flush()
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} " + " ".join(f"k{k} {rec[f'k{k}']['e'] * 1e3:.0f}" for k in (40, 50, 60))
              + f" ({time.perf_counter() - t0:.1f}s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
