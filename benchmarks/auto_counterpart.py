"""Issue 16 study: the symmetric counterpart of the search's best candidates as extra hypotheses.

Why: in the first 50 eigenfunctions a 180-degree turn of the body looks like its left-right mirror
(the body is nearly front-back symmetric at that scale), so the search's wrong choice ``t`` (a turn,
t = Turn o r for the right map r) has ``C_t ~ C_r C_S`` with ``C_S`` the source's own left-right
symmetry. ``C_t C_S`` is then close to the right map at low frequencies, and it keeps the high
coefficients the winner's coarse refinement found (the right candidate of the pool started from a
worse fit). For a right winner r, the counterpart r o S is a mirror image, which the orientation
gate ranks last.

``C_S`` comes from the source alone: the descriptor fit of the source with itself and the
orientation term's sign flipped (it prefers orientation-reversing maps), coarsely refined on the
samples like every candidate. For the study, counterparts of the ``--top`` distinct best candidates
are added to the product's pool and the pool is re-ranked by the product's rule
(corrkit.hypotheses.coarse_rank); errors on every 5th ground-truth line (auto_common.Scorer). Two
ways to refine a counterpart: ``trunc`` (its 30 x 30 block, then the coarse ZoomOut 30 -> 50 of the
search) and ``k50`` (two ZoomOut iterations at k = 50 from the full 50 x 50 product). Training pairs
only (auto_common.train_pair_set). One JSON line per pair; resumable.

    python benchmarks/auto_counterpart.py OUT.jsonl [--limit N] [--top 3]
    python benchmarks/auto_counterpart.py OUT.jsonl --report
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, open_resumable, pending_pairs, subject
from auto_local_scores import VARIANT, study_pairs

from corrkit.hypotheses import WKS_BAND, Candidate, DescriptorFit, coarse_rank, distinct_best, search_hypotheses
from corrkit.map_scores import DescriptorBand, SampleGeometry, orientation, ranking_scores
from corrkit.sampled_pair import SampledPair, coarse_zoomout
from corrkit.threads import blas_threads, set_thread_budget


def self_symmetry(M, k_end: int = 50, seed: int = 0) -> tuple[np.ndarray, float]:
    """``(C_S (k_end, k_end), orientation score)`` of the source's own left-right symmetry."""
    fit = DescriptorFit.build(M, M)
    C0 = fit.solve(**VARIANT, orient_sign=-1.0)
    pair = SampledPair.build(M, M, k_end, 500, seed)
    C, q = coarse_zoomout(pair, C0, k_end, 5)
    return C, orientation(SampleGeometry.build(pair, distances=False), q)


def refine_k50(pair: SampledPair, C: np.ndarray, steps: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """``steps`` ZoomOut iterations at the size of ``C``; returns ``(C, q)``."""
    q = pair.match(C)
    for _ in range(steps):
        C = pair.fmap(q, C.shape[0])
        q = pair.match(C)
    return C, q


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--top", type=int, default=3)
    args = ap.parse_args()
    if args.report:
        report(args.out)
        return
    set_thread_budget(1)
    pairs = study_pairs(args.limit)
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        sc = Scorer(i, j)
        with blas_threads(1):
            fit = DescriptorFit.build(M, N)
            best, cands, _ = search_hypotheses(M, N, fit, VARIANT)
            t1 = time.perf_counter()
            C_S, ori_S = self_symmetry(M)
            pair = SampledPair.build(M, N, 50, 500, 0)
            geom = SampleGeometry.build(pair, distances=False)
            held = min(M.eigenpairs_in_memory, N.eigenpairs_in_memory)
            band = DescriptorBand.build(pair, k=min(100, max(pair.k, held)), band=WKS_BAND)
            tops = distinct_best(cands, args.top, coarse_rank(cands))
            extra = []
            for t in tops:
                Cc = cands[t].C @ C_S
                for how in ("trunc", "k50"):
                    C, q = coarse_zoomout(pair, Cc[:30, :30], 50, 5) if how == "trunc" else refine_k50(pair, Cc)
                    e, s = sc.lines_error(pair, C, 5)
                    extra.append({"of": t, "how": how, "e": e, "s": s,
                                  **ranking_scores(pair, geom, C, q, None, band)})
            t_cp = time.perf_counter() - t1
            rows = []
            errs: dict[bytes, tuple[float, float]] = {}
            for c in cands:
                key = c.q.tobytes()
                if key not in errs:
                    errs[key] = sc.lines_error(pair, c.C, 5)
                rows.append({**c.summary(), "e": errs[key][0], "s": errs[key][1]})
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best, "ori_S": ori_S,
               "tops": tops, "t_counterparts": t_cp, "candidates": rows, "extra": extra}
        out.write(json.dumps(rec) + "\n")
        out.flush()
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} sel e {rows[best]['e'] * 1e3:.0f} sym ori {ori_S:.2f} counterparts "
              + " ".join(f"{x['how']}{x['of']}:{x['e'] * 1e3:.0f}/o{x['orientation']:.2f}" for x in extra)
              + f" ({time.perf_counter() - t0:.1f}s, cp {t_cp:.1f}s)", file=sys.stderr, flush=True)


def _select(rows: list[dict]) -> int:
    cs = [Candidate(str(k), None, scores={a: r[a] for a in ("embedding", "laplacian", "orientation", "coverage",
                                                             "wks_band")}) for k, r in enumerate(rows)]
    return int(np.argmin(coarse_rank(cs)))


def report(path: str) -> None:
    """Mean coarse error, pairs above 50, repairs and breaks of each variant against the product."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    e0 = np.array([r["candidates"][r["selected"]]["e"] for r in recs])
    print(f"{len(recs)} training pairs; product: mean {e0.mean() * 1e3:.1f}, > 50: {int((e0 > 0.05).sum())}")
    for how in ("trunc", "k50"):
        for top in (1, 2, 3):
            e = []
            for r in recs:
                ex = [x for x in r["extra"] if x["how"] == how and x["of"] in r["tops"][:top]]
                pool = r["candidates"] + ex
                e.append(pool[_select(pool)]["e"])
            e = np.array(e)
            rep, brk = (e0 > 0.05) & (e <= 0.05), (e0 <= 0.05) & (e > 0.05)
            ch = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}->{b * 1e3:.0f}"
                  for r, a, b in zip(recs, e0, e, strict=True) if abs(a - b) > 0.005]
            print(f"| {how} | top {top} | {e.mean() * 1e3:.1f} | {int((e > 0.05).sum())} | +{int(rep.sum())} "
                  f"−{int(brk.sum())} | {'; '.join(ch)} |")


if __name__ == "__main__":
    main()
