"""Issue 16 study: the whole automatic pipeline on training pairs, with and without the search.

For every training pair (auto_common.train_pair_set; shapes 0-79 only): the plain descriptor fit
and the search's selection (corrkit.hypotheses.search_hypotheses, the product's code and defaults),
handed to IFM* and ZoomOut* (registry refiners, samples=500) as the selected hypothesis's fitted
C0 and, for IFM*, also as the low 30 x 30 block of its coarse refined map. Records every
candidate's scores and the final errors (and against the mirrored ground truth). One JSON line per pair.

    python benchmarks/auto_train_final.py OUT.jsonl [--every 1] [--hypotheses 32]
"""

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, load_shape, open_resumable, subject, train_pair_set

from corrkit.hypotheses import DescriptorFit, search_hypotheses
from corrkit.maps import InitialMap
from corrkit.pipeline import refine
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--every", type=int, default=1)
ap.add_argument("--hypotheses", type=int, default=32)
ap.add_argument("--reverse", action="store_true")
args = ap.parse_args()
set_thread_budget(1)
pairs = train_pair_set()[:: args.every]
if args.reverse:
    pairs = pairs[::-1]
done, out = open_resumable(args.out)
METHODS = {"ifm*": ("ifm", {"samples": 500}), "zoomout*": ("zoomout", {"samples": 500})}
VARIANT = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}


def run(M, N, C, method):
    name, params = METHODS[method]
    t = time.perf_counter()
    states = list(refine(M, N, InitialMap(np.array(C, copy=True)), name, params))
    p = states[-1].p2p
    return p, time.perf_counter() - t


for n, (i, j) in enumerate(pairs):
    if (i, j) in done:
        continue
    t0 = time.perf_counter()
    M, N = load_shape(i), load_shape(j)
    sc = Scorer(i, j)
    with blas_threads(1):
        fit = DescriptorFit.build(M, N)
        best, cands, timings = search_hypotheses(M, N, fit, VARIANT, args.hypotheses)
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best, "timings": timings,
               "candidates": [c.summary() for c in cands], "results": {}}
        k = fit.k
        inputs = {"fit": cands[0].C0, "sel": cands[best].C0, "sel_C1": cands[best].C[:k, :k]}
        for label, C in inputs.items():
            for method in ("ifm*", "zoomout*"):
                if method == "zoomout*" and label == "sel_C1":
                    continue
                if label == "sel" and best == 0:
                    rec["results"][f"{label}/{method}"] = rec["results"][f"fit/{method}"]
                    continue
                p, secs = run(M, N, C, method)
                rec["results"][f"{label}/{method}"] = {"e": sc.error(p), "s": sc.sym_error(p), "seconds": secs}
    out.write(json.dumps(rec) + "\n")
    out.flush()
    res = rec["results"]
    print(f"[{n + 1}/{len(pairs)}] {i}-{j} sel {cands[best].label}: " + " ".join(
        f"{key}={v['e'] * 1e3:.0f}" for key, v in res.items()) + f" ({time.perf_counter() - t0:.0f}s)",
        file=sys.stderr, flush=True)
