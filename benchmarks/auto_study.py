"""Issue 16 study, round 1: every hypothesis of every training pair, refined on samples and scored.

For each training pair (benchmarks/auto_common.train_pair_set: 40 intra-subject, 80 cross-subject,
shapes 0-79 only): the descriptor fit (orientation term +1, -1, off) and the fits with a prior on
the signs of the first K eigenfunctions (all 2^(K-1) sign vectors), each refined by coarse ZoomOut
on 500 samples (30 -> k_end, step k_step), with every ground-truth-free score of
corrkit.map_scores and the dense errors (for the study only). One JSON line per pair.

    python benchmarks/auto_study.py OUT.jsonl [--k-end 50] [--k-step 5] [--prior-k 6] [--w-prior 10]
"""

import argparse
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, Scorer, ground_truth, load_shape, subject, train_pair_set

from corrkit.hypotheses import DescriptorFit, sign_hypotheses
from corrkit.map_scores import SampleGeometry, all_scores
from corrkit.sampled_pair import SampledPair, coarse_zoomout
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--k-end", type=int, default=50)
ap.add_argument("--k-step", type=int, default=5)
ap.add_argument("--prior-k", type=int, default=6)
ap.add_argument("--w-prior", type=float, default=10.0)
ap.add_argument("--no-orient-prior", action="store_true", help="also the sign priors without the orientation term")
ap.add_argument("--limit", type=int)
ap.add_argument("--every", type=int, default=1)
ap.add_argument("--reverse", action="store_true", help="highest source shape first")
args = ap.parse_args()
set_thread_budget(1)
pairs = train_pair_set()[:: args.every][: args.limit]
if args.reverse:
    pairs = sorted(pairs, key=lambda p: -p[0])
out = open(RESULTS / args.out if "/" not in args.out else args.out, "a")
K = args.prior_k
for n_pair, (i, j) in enumerate(pairs):
    t_pair = time.perf_counter()
    M, N = load_shape(i), load_shape(j)
    with blas_threads(1):
        gs, gt = ground_truth(i, j)
        evM, phM = M.eigenbasis(100)
        evN, phN = N.eigenbasis(100)
        Cgt = np.linalg.lstsq(phN[gt, :K], phM[gs, :K], rcond=None)[0]
        true_signs = np.sign(np.diag(Cgt)).astype(int).tolist()
        t = time.perf_counter()
        fit = DescriptorFit.build(M, N)
        t_fit = time.perf_counter() - t
        t = time.perf_counter()
        pair = SampledPair.build(M, N, 100)
        geom = SampleGeometry.build(pair, desc_M=fit.desc_M, desc_N=fit.desc_N)
        t_geom = time.perf_counter() - t
        sc = Scorer(i, j)
        hyps = [("fit", None, {}), ("fit_flip", None, {"orient_sign": -1.0}), ("fit_noorient", None, {"w_orient": 0.0})]
        for S in sign_hypotheses(K):
            s = np.diag(S).astype(int).tolist()
            hyps.append(("prior", s, {"prior_k": K, "w_prior": args.w_prior}))
            if args.no_orient_prior:
                hyps.append(("prior_noorient", s, {"prior_k": K, "w_prior": args.w_prior, "w_orient": 0.0}))
        rows = []
        t_coarse = 0.0
        for kind, s, variant in hyps:
            C0 = fit.solve(None if s is None else np.array(s, float), **variant)
            t = time.perf_counter()
            C1, q = coarse_zoomout(pair, C0, args.k_end, args.k_step)
            scores = all_scores(pair, geom, C1, q)
            scores.update({f"E_{k}": v for k, v in fit.energies(C1).items()})
            scores.update({f"E0_{k}": v for k, v in fit.energies(C0).items()})
            t_coarse += time.perf_counter() - t
            p1 = pair.dense(C1)
            row = {"kind": kind, "signs": s, **{k: round(v, 6) for k, v in scores.items()},
                   "e1": sc.error(p1), "sym1": sc.sym_error(p1)}
            if s is None:
                p0 = pair.dense(C0)
                row["e0"], row["sym0"] = sc.error(p0), sc.sym_error(p0)
            rows.append(row)
    rec = {"pair": [i, j], "cross": subject(i) != subject(j), "true_signs": true_signs, "t_fit": t_fit,
           "t_geom": t_geom, "t_coarse": t_coarse, "k_end": args.k_end, "k_step": args.k_step,
           "w_prior": args.w_prior, "hyps": rows}
    out.write(json.dumps(rec) + "\n")
    out.flush()
    best = min(rows, key=lambda r: r["e1"])
    print(f"[{n_pair + 1}/{len(pairs)}] {i}-{j} fit {rows[0]['e1'] * 1e3:.0f} best {best['e1'] * 1e3:.0f} "
          f"({best['kind']} {best['signs']}) coarse {t_coarse:.2f}s pair {time.perf_counter() - t_pair:.1f}s",
          file=sys.stderr, flush=True)
