"""Issue 16 study: scores of the fully refined finalists (IFM*), to separate what coarse maps cannot.

For every pair of a round-1 study file, the top-N prior hypotheses by the round-1 rule are refined by
IFM* (the registry's ifm with samples=500, its defaults otherwise) from their 30 x 30 C0, and the
final dense maps scored: Dirichlet energy ratio, coverage, the refiner's last energy, and the
ground-truth error (study only). One JSON line per pair.

    python benchmarks/auto_finalists_ifm.py results/auto_study_r1.jsonl OUT.jsonl [--top 3]
"""

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, load_shape, open_resumable, stage1_top

from corrkit import evaluation as ev
from corrkit.hypotheses import DescriptorFit
from corrkit.maps import InitialMap
from corrkit.pipeline import refine
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("study")
ap.add_argument("out")
ap.add_argument("--top", type=int, default=3)
ap.add_argument("--w-prior", type=float, default=10.0)
ap.add_argument("--refiner", default="ifm:samples=500")
args = ap.parse_args()
set_thread_budget(1)
name, *kv = args.refiner.split(":")
rparams = dict(item.split("=") for item in kv)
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
        sc = Scorer(i, j)
        rows = []
        for h in top:
            C = fit.solve(np.array(h["signs"], float), prior_k=6, w_prior=args.w_prior)
            t = time.perf_counter()
            for state in refine(M, N, InitialMap(C), name, rparams):  # noqa: B007 (the last state is used below)
                pass
            p = state.p2p
            secs = time.perf_counter() - t
            rows.append({"signs": h["signs"], "r1_e": h["e1"], "e": sc.error(p), "s": sc.sym_error(p),
                         "energy": float(state.energy), "smooth": ev.map_smoothness(p, M, N),
                         "coverage": ev.coverage(p, M.n_vertices), "seconds": secs})
    out.write(json.dumps({"pair": [i, j], "cross": r["cross"], "finalists": rows}) + "\n")
    out.flush()
    print(f"[{n + 1}/{len(recs)}] {i}-{j} {time.perf_counter() - t0:.1f}s "
          + " ".join(f"{x['e'] * 1e3:.0f}/{x['smooth']:.2f}" for x in rows), file=sys.stderr, flush=True)
