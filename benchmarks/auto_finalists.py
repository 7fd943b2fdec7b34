"""Issue 16 study: do deeper coarse refinements separate the finalists that k = 50 cannot?

For every pair of a round-1 study file, the top-N prior hypotheses by the round-1 rule (orientation
>= 0.6, then embedding + Laplacian residual relative to the pool's medians) are refined further by
coarse ZoomOut on the samples (50 -> 100, step 5; optionally on more samples), with the scores at
k = 50, 70, 100 and the error on every 10th ground-truth line. One JSON line per pair.

    python benchmarks/auto_finalists.py results/auto_study_r1.jsonl OUT.jsonl [--top 4] [--samples 500]
"""

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, load_shape, open_resumable, stage1_top

from corrkit.hypotheses import DescriptorFit
from corrkit.map_scores import SampleGeometry, all_scores
from corrkit.sampled_pair import SampledPair
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("study")
ap.add_argument("out")
ap.add_argument("--top", type=int, default=4)
ap.add_argument("--samples", type=int, default=500)
ap.add_argument("--w-prior", type=float, default=10.0)
args = ap.parse_args()
set_thread_budget(1)
recs = [json.loads(line) for line in open(args.study)]
done, out = open_resumable(args.out)
for n, r in enumerate(recs):
    i, j = r["pair"]
    if (i, j) in done:
        continue
    t0 = time.perf_counter()
    top = stage1_top(r["hyps"], args.top)
    M, N = load_shape(i), load_shape(j)
    with blas_threads(1):
        fit = DescriptorFit.build(M, N)
        pair = SampledPair.build(M, N, 100, samples=args.samples)
        geom = SampleGeometry.build(pair, desc_M=fit.desc_M, desc_N=fit.desc_N)
        sc = Scorer(i, j)
        rows = []
        for h in top:
            C = fit.solve(np.array(h["signs"], float), prior_k=6, w_prior=args.w_prior)
            q = pair.match(C)
            row = {"signs": h["signs"], "r1_e": h["e1"], "r1_sym": h["sym1"]}
            for k in range(35, 101, 5):
                C = pair.fmap(q, k)
                q = pair.match(C)
                if k in (50, 70, 100):
                    s = all_scores(pair, geom, C, q)
                    s["e"], s["s"] = sc.lines_error(pair, C, 10)
                    row[str(k)] = {a: round(b, 6) for a, b in s.items()}
            rows.append(row)
    out.write(json.dumps({"pair": [i, j], "cross": r["cross"], "finalists": rows}) + "\n")
    out.flush()
    print(f"[{n + 1}/{len(recs)}] {i}-{j} {time.perf_counter() - t0:.1f}s", file=sys.stderr, flush=True)
