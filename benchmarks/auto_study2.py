"""Issue 16 study, round 2: sign-prior weight, coarse depth and pool, on the training pairs.

Per training pair (auto_common.train_pair_set) and per hypothesis: the fit with a prior on the
signs of the first K eigenfunctions (all 2^(K-1) sign vectors) for several prior weights, with the
orientation term (and at one weight without it), plus the plain fit; each refined by coarse ZoomOut
on 500 samples (30 -> 60, step 5) with the ground-truth-free scores recorded at k = 40, 50, 60 and
the error estimated on every 10th ground-truth line (study only). One JSON line per pair.

    python benchmarks/auto_study2.py OUT.jsonl [--weights 1,3,10,30] [--prior-k 6]
"""

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, load_shape, open_resumable, subject, train_pair_set

from corrkit.hypotheses import DescriptorFit, sign_hypotheses
from corrkit.map_scores import SampleGeometry, coverage, embedding_residual, laplacian_residual, orientation
from corrkit.sampled_pair import SampledPair
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--weights", default="1,3,10,30")
ap.add_argument("--noorient-weight", type=float, default=10.0)
ap.add_argument("--prior-k", type=int, default=6)
ap.add_argument("--levels", default="40,50,60")
ap.add_argument("--every", type=int, default=1)
ap.add_argument("--limit", type=int)
ap.add_argument("--lines-every", type=int, default=10)
args = ap.parse_args()
set_thread_budget(1)
levels = [int(x) for x in args.levels.split(",")]
weights = [float(x) for x in args.weights.split(",")]
pairs = train_pair_set()[:: args.every][: args.limit]
done, out = open_resumable(args.out)
K = args.prior_k
for n_pair, (i, j) in enumerate(pairs):
    if (i, j) in done:
        continue
    t_pair = time.perf_counter()
    M, N = load_shape(i), load_shape(j)
    with blas_threads(1):
        fit = DescriptorFit.build(M, N)
        pair = SampledPair.build(M, N, 100)
        geom = SampleGeometry.build(pair)
        sc = Scorer(i, j)
        hyps = [("fit", None, {})]
        for w in weights:
            hyps += [(f"prior{w:g}", np.diag(S), {"prior_k": K, "w_prior": w}) for S in sign_hypotheses(K)]
        if args.noorient_weight > 0:
            hyps += [(f"noorient{args.noorient_weight:g}", np.diag(S),
                      {"prior_k": K, "w_prior": args.noorient_weight, "w_orient": 0.0}) for S in sign_hypotheses(K)]
        rows = []
        for kind, s, variant in hyps:
            C = fit.solve(s, **variant)
            q = pair.match(C)
            row = {"kind": kind, "signs": None if s is None else s.astype(int).tolist()}
            k = 30
            while k < levels[-1]:
                k += 5
                C = pair.fmap(q, k)
                q = pair.match(C)
                if k in levels:
                    scores = {"embedding": embedding_residual(pair, C, q), "orientation": orientation(geom, q),
                              "laplacian": laplacian_residual(C, pair.evals_M, pair.evals_N),
                              "coverage": coverage(q, len(pair.idx_M))}
                    row[str(k)] = {a: round(b, 6) for a, b in scores.items()}
                    row[str(k)]["e"], row[str(k)]["s"] = sc.lines_error(pair, C, args.lines_every)
            rows.append(row)
    rec = {"pair": [i, j], "cross": subject(i) != subject(j), "levels": levels, "hyps": rows}
    out.write(json.dumps(rec) + "\n")
    out.flush()
    best = min(rows, key=lambda r: r[str(levels[1])]["e"])
    print(f"[{n_pair + 1}/{len(pairs)}] {i}-{j} fit {rows[0][str(levels[1])]['e'] * 1e3:.0f} best "
          f"{best[str(levels[1])]['e'] * 1e3:.0f} ({best['kind']}) pair {time.perf_counter() - t_pair:.1f}s",
          file=sys.stderr, flush=True)
