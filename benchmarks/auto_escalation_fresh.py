"""Issue 16, round 12: the escalation below a low confidence, on fresh training pairs.

Per pair this runs the product's search (:func:`corrkit.hypotheses.search_hypotheses`, the confidence
check of round 10 unchanged) with the escalation at ``--record-below`` (above any threshold a rule
may use, so one record replays every rule at or below it), all three sources (``next`` included) and
the HKS fit as the alternative source, as :func:`corrkit.initial.descriptor_fmap` builds it.
:func:`corrkit.hypotheses.probe_map` is wrapped (not changed) to record each probe's error ``e``
and mirrored error ``s`` (study only), keyed by its ``C0``.

The record holds the map the product keeps (``kept``: the confidence check's choice, i.e. the product
without the escalation) and every map the escalation probed (``next``, ``reverse``, ``hks``: confidence, errors),
so ``auto_escalation_sources_report.py`` replays any rule (sources, ``t_low`` <= ``--record-below``,
margin). The chosen map's error is its probe's error, the IFM* map ``corrkit bench`` reports.

Pairs: ``--fresh N`` random training pairs (shapes 0-79, seed ``--seed``) excluding the 120 study pairs
and every pair in any recorded study file (``benchmarks/results/**/auto_*.jsonl``, this run's own
output left out so that a resumed run draws the same pairs).

    python benchmarks/auto_escalation_fresh.py results/auto12/auto_esc_fresh14.jsonl --fresh 300 --seed 14
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from auto_common import RESULTS, Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_failset import failset_pairs
from auto_finalists3 import recorded_pairs
from auto_local_scores import VARIANT

from corrkit import escalation as E
from corrkit import hypotheses as H
from corrkit.threads import blas_threads, set_thread_budget


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--fresh", type=int, default=300)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--record-below", type=float, default=0.75)
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    set_thread_budget(1)
    own = {tuple(sorted(json.loads(x)["pair"])) for x in open(RESULTS / args.out if "/" not in args.out else
                                                               args.out) if x.strip()} \
        if Path(RESULTS / args.out if "/" not in args.out else args.out).exists() else set()
    exclude = recorded_pairs() - own
    pairs = failset_pairs(args.fresh, args.seed, exclude)
    assert not set(pairs) & exclude
    print(f"{len(exclude)} recorded pairs excluded; {sum(subject(i) != subject(j) for i, j in pairs)} of "
          f"{len(pairs)} across subjects", file=sys.stderr, flush=True)
    pairs = pairs[: args.limit]
    done, out = open_resumable(args.out)
    original = H.probe_map
    # the study records the ranking's next candidates too (not a product source), to replay rules with them
    E.ESCALATE_SOURCES = ("next", "reverse", "alternative")
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)
        probes: dict[bytes, dict] = {}  # forward probes by their C0

        def recording_probe(source, target, C0, seed=0, probe=None, _probes=probes, _sc=sc, _M=M):
            c = time.process_time()
            p2p = original(source, target, C0, seed, probe)
            if source is _M:  # the forward direction (the reverse search's own check is off)
                _probes[np.asarray(C0).tobytes()] = {"e": _sc.error(p2p), "s": _sc.sym_error(p2p),
                                                      "cpu": time.process_time() - c}
            return p2p

        def key(C0) -> bytes:
            return np.asarray(C0).tobytes()

        H.probe_map = recording_probe
        try:
            with blas_threads(1):
                for s in (M, N):
                    s.eigenbasis(100)
                info: dict = {}
                c, w = time.process_time(), time.perf_counter()
                best, cands, timings = H.search_hypotheses(
                    M, N, H.DescriptorFit.build(M, N), VARIANT, info=info, escalate_below=args.record_below,
                    alternative_fit=lambda _M=M, _N=N: H.DescriptorFit.build(_M, _N, descriptor="hks"))
                cpu, wall = time.process_time() - c, time.perf_counter() - w
        finally:
            H.probe_map = original
        rec_cf = info["confidence"]
        esc = rec_cf.get("escalation")
        k = rec_cf["refined"][max(range(len(rec_cf["refined"])), key=lambda r: rec_cf["confidence"][r])]
        kept = {"index": k, "conf": max(rec_cf["confidence"]), **probes[key(cands[k].C0)]}
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "kept": kept, "confidence": rec_cf,
               "selected": best, "timings": timings, "search_cpu": cpu, "search_wall": wall}
        for src in ("next", "reverse", "alternative"):
            rec["hks" if src == "alternative" else src] = [
                {"index": idx, "conf": v, **probes[key(cands[idx].C0)]}
                for s, idx, v in zip(esc["sources"], esc["candidates"], esc["confidence"], strict=True) if s == src
            ] if esc else []
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()

        def fmt(ps):
            return " ".join(f"{p['e'] * 1e3:.0f}/{p['conf']:.3f}" for p in ps)

        print(f"[{n + 1}/{len(pairs)}] {i}-{j} kept {fmt([kept])}"
              + (f" | next {fmt(rec['next'])} | rev {fmt(rec['reverse'])} | hks {fmt(rec['hks'])}" if esc else "")
              + f" {rec['seconds']:.1f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
