"""Issue 16, round 7: a larger training failure set for the search's last stage (training shapes only).

The 120 study pairs (auto_common.train_pair_set) leave 2 coarse failures, too few to choose between
fixes. This runs the product's search (corrkit.hypotheses.search_hypotheses, defaults) on many more
training pairs (``--pairs`` random pairs of shapes 0-79 not in the study set, fixed ``--seed``; about
90 % across subjects) and records per pair every distinct coarse candidate (its stage-1 rank
``coarse_rank``, its final score, its scores, its coarse error ``e`` and mirrored error ``s`` on every
5th ground-truth line), and, for the ``--top`` best distinct candidates by stage-1 rank, extra
ground-truth-free measurements to replay rules offline (``auto_failset_report.py``):

- ``tw2000`` / ``tw1000``: the twist score (95th percentile) on 2000 / 1000 farthest-point samples;
- ``rev2000``: the fraction of counted 2000-sample neighbourhoods whose local map reverses orientation;
- ``cnt2000``: the fraction of samples with a counted, orientation-keeping local map;
- ``cov2000``: the fraction of the 2000 source samples hit by the 2000-sample map;
- refined on the 2000 samples by ZoomOut from k = 50 to 80 (steps of 10): ``r_emb`` (its embedding
  residual per sample), ``r_cov`` (coverage), ``r_tw`` (twist) and ``r_e`` (its coarse error).

One JSON line per pair, resumable.

    python benchmarks/auto_failset.py OUT.jsonl [--pairs 400] [--seed 7] [--top 5] [--limit N]
    python benchmarks/auto_failset.py OUT.jsonl --study     # the same records for the 120 study pairs
    python benchmarks/auto_failset.py OUT.jsonl --seed 8 --exclude results/auto_failset.jsonl   # fresh pairs
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, geodesics, open_resumable, pending_pairs, subject, train_pair_set
from auto_local_scores import VARIANT

from corrkit.hypotheses import DescriptorFit, coarse_rank, search_hypotheses
from corrkit.map_scores import coverage, embedding_residual, rotation_angles
from corrkit.sampled_pair import SampledPair, coarse_zoomout
from corrkit.threads import blas_threads, set_thread_budget


def failset_pairs(count: int, seed: int = 7, exclude: set | None = None) -> list[tuple[int, int]]:
    """``count`` random training pairs (source < target, shapes 0-79) not in the 120 study pairs
    nor in ``exclude``."""
    rng = np.random.default_rng(seed)
    study = set(train_pair_set())
    out: list[tuple[int, int]] = []
    seen = study | (exclude or set())
    while len(out) < count:
        i, j = sorted(rng.choice(80, 2, replace=False).tolist())
        if (i, j) not in seen:
            seen.add((i, j))
            out.append((i, j))
    return out


def dense_scores(pair: SampledPair, q: np.ndarray) -> dict:
    """Twist (95th percentile), reversed fraction, counted fraction and coverage of the sampled map ``q``."""
    from corrkit.map_scores import filtered_local_maps

    loc = filtered_local_maps(pair, q)
    det = np.linalg.det(loc["A"])
    cnt = loc["counted"]
    ang = rotation_angles(pair, q)
    return {"tw": float(np.percentile(ang, 95)) if len(ang) else 180.0,
            "rev": float((det[cnt] < 0).mean()) if cnt.any() else 1.0,
            "cnt": float((cnt & (det > 0)).mean()),
            "cov": coverage(q, len(pair.idx_M))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--limit", type=int)
    ap.add_argument("--study", action="store_true", help="the 120 study pairs (auto_common.train_pair_set) instead")
    ap.add_argument("--exclude", nargs="*", default=[],
                    help="record files of this script whose pairs are left out (fresh pairs for a held-out check)")
    args = ap.parse_args()
    set_thread_budget(1)
    # Pairs already recorded elsewhere must not count again as held out.
    exclude = {tuple(json.loads(x)["pair"]) for path in args.exclude for x in open(path) if x.strip()}
    pairs = (train_pair_set() if args.study else failset_pairs(args.pairs, args.seed, exclude))[: args.limit]
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()  # 100 MB a source shape: keep one
        sc = Scorer(i, j)
        with blas_threads(1):
            ts = time.perf_counter()
            best, cands, timings = search_hypotheses(M, N, DescriptorFit.build(M, N), VARIANT)
            t_search = time.perf_counter() - ts
            stage1 = coarse_rank(cands)
            groups: dict[bytes, list[int]] = {}
            for idx, c in enumerate(cands):
                groups.setdefault(c.q.tobytes(), []).append(idx)
            order = sorted(groups.values(), key=lambda g: (min(stage1[x] for x in g), g[0]))
            sampled = SampledPair.build(M, N, 50, 500, 0)
            d2000 = SampledPair.build(M, N, 80, 2000, 0)
            d1000 = SampledPair.build(M, N, 50, 1000, 0)
            rows = []
            for rank, g in enumerate(order):
                c = cands[g[0]]
                e, s = sc.lines_error(sampled, c.C)
                row = {"labels": [cands[x].label for x in g], "stage1": float(min(stage1[x] for x in g)),
                       "score": float(min(cands[x].score for x in g)), "e": e, "s": s,
                       "selected": best in g, **{k: float(v) for k, v in c.scores.items()}}
                if rank < args.top:
                    C = c.C
                    q2 = d2000.match(C)
                    for key, v in dense_scores(d2000, q2).items():
                        row[f"{key}2000"] = v
                    row["tw1000"] = dense_scores(d1000, d1000.match(C))["tw"]
                    Cr, qr = coarse_zoomout(d2000, C, 80, 10)
                    rd = dense_scores(d2000, qr)
                    row.update({"r_emb": embedding_residual(d2000, Cr, qr), "r_cov": rd["cov"],
                                "r_tw": rd["tw"], "r_rev": rd["rev"], "r_e": sc.lines_error(sampled, Cr)[0]})
                rows.append(row)
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "search_s": t_search,
               "timings": timings, "seconds": time.perf_counter() - t0, "candidates": rows}
        out.write(json.dumps(rec) + "\n")
        out.flush()
        sel = next(r for r in rows if r["selected"])
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} selected {sel['e'] * 1e3:.0f} (first by stage 1 "
              f"{rows[0]['e'] * 1e3:.0f}, best {min(r['e'] for r in rows) * 1e3:.0f}) "
              f"{rec['seconds']:.1f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
