"""Which extra hypothesis sources ever hold a right map where the confidence check keeps an unconfident one.

Round 12 (issue 16), step 1b. The pairs are the recorded training pairs whose kept map (the product's
confidence check, replayed by ``auto_escalation_records.py``) has confidence below ``--below``: right
maps, swaps and scrambled maps alike, so that both repairs and breaks can be counted. Per pair:

- ``kept``: the product's search (round 10's check) and the map it keeps, probed as in the product;
- ``next``: (a) the next distinct candidates of the product's ranking (3rd..6th), each probed by IFM*;
- ``reverse``: (b) the product's search from target to source; the best 3 distinct candidates'
  ``C0`` transposed (the inverse of a near-orthogonal map) and probed in the forward direction;
- ``hks``: (c) the search on an HKS descriptor fit (same coarse refinement and check); its kept map.

Every probe records its confidence (``corrkit.map_scores.probe_confidence``), error ``e`` and mirrored
error ``s`` (study only) and CPU seconds. Training shapes only.

    python benchmarks/auto_escalation_sources.py results/auto12/auto_esc_sources.jsonl --below 0.72
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from auto_common import Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_escalation_records import kept_fin3, kept_fresh11, load
from auto_local_scores import VARIANT

from corrkit import hypotheses as H
from corrkit.map_scores import probe_confidence
from corrkit.threads import blas_threads, set_thread_budget


def low_pairs(below: float) -> list[tuple[int, int]]:
    """Recorded training pairs whose kept map's confidence is below ``below``, least confident first."""
    rows = [(r["pair"], kept_fresh11(r)[0])
            for f in ("auto10/auto_conf_fresh11.jsonl", "auto10/auto_conf_records.jsonl") for r in load(f)]
    rows += [(r["pair"], kept_fin3(r)[0]) for f in ("auto11/auto_fin3_fresh12.jsonl", "auto11/auto_fin3_fresh13.jsonl")
             for r in load(f)]
    seen: dict[tuple[int, int], float] = {}
    for p, c in rows:
        seen.setdefault(tuple(p), c)
    return [p for p, c in sorted(seen.items(), key=lambda x: x[1]) if c < below]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--below", type=float, default=0.72)
    ap.add_argument("--next", type=int, default=4, help="next distinct candidates to probe")
    ap.add_argument("--reverse", type=int, default=3, help="reverse-direction finalists to probe")
    args = ap.parse_args()
    set_thread_budget(1)
    pairs = low_pairs(args.below)
    print(f"{len(pairs)} pairs below {args.below}", file=sys.stderr, flush=True)
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)

        def probe(C0, _M=M, _N=N, _sc=sc) -> dict:
            c = time.process_time()
            p2p = H.probe_map(_M, _N, C0)
            return {"conf": probe_confidence(_M, _N, p2p), "e": _sc.error(p2p), "s": _sc.sym_error(p2p),
                    "cpu": time.process_time() - c}

        with blas_threads(1):
            for s in (M, N):
                s.eigenbasis(100)
            info: dict = {}
            c = time.process_time()
            best, cands, _ = H.search_hypotheses(M, N, H.DescriptorFit.build(M, N), VARIANT, info=info)
            rec = {"pair": [i, j], "cross": subject(i) != subject(j), "search_cpu": time.process_time() - c,
                   "confidence": info["confidence"], "kept": {**probe(cands[best].C0), "index": best}}
            refined = set(info["confidence"]["refined"])
            order = [k for k in H.distinct_best(cands, len(refined) + args.next + 2) if k not in refined]
            rec["next"] = [{**probe(cands[k].C0), "index": k} for k in order[: args.next]]
            c = time.process_time()
            rinfo: dict = {}
            rbest, rcands, _ = H.search_hypotheses(N, M, H.DescriptorFit.build(N, M), VARIANT, info=rinfo)
            rec["reverse_search_cpu"] = time.process_time() - c
            rorder = [rbest] + [k for k in H.distinct_best(rcands, args.reverse + 1)
                                if rcands[k].q.tobytes() != rcands[rbest].q.tobytes()]
            rec["reverse"] = [{**probe(rcands[k].C0.T), "index": k} for k in rorder[: args.reverse]]
            c = time.process_time()
            hinfo: dict = {}
            hbest, hcands, _ = H.search_hypotheses(M, N, H.DescriptorFit.build(M, N, descriptor="hks"), VARIANT,
                                                   info=hinfo)
            rec["hks_search_cpu"] = time.process_time() - c
            rec["hks"] = [{**probe(hcands[hbest].C0), "index": hbest}]
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()

        def fmt(ps):
            return " ".join(f"{p['e'] * 1e3:.0f}/{p['conf']:.3f}" for p in ps)

        print(f"[{n + 1}/{len(pairs)}] {i}-{j} kept {fmt([rec['kept']])} | next {fmt(rec['next'])} | rev "
              f"{fmt(rec['reverse'])} | hks {fmt(rec['hks'])} {rec['seconds']:.0f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
