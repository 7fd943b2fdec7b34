"""Issue 16, round 12 (esc12): cheaper variants of the escalation, recorded on its escalating training pairs.

Pairs: the pairs of ``results/auto12/auto_esc_fresh14.jsonl``, ``auto_esc_fresh15.jsonl`` and
``auto_esc_sources.jsonl`` whose kept confidence (round 10's check, the product without the
escalation) is below 0.7, i.e. every recorded training pair the product escalates on. Per pair:

- ``kept``: the product's search with the escalation off (``escalate_below=0``) and the map it keeps;
- ``reverse``: for each variant ``h<hypotheses>`` / ``h<hypotheses>nt`` (``nt``: no twist stage,
  :data:`corrkit.hypotheses.TWIST_FINALISTS` set to 1 inside it), the search from target to source
  on :func:`corrkit.escalation.reverse_fit` without its own check; its best 3 distinct finalists in
  the product's order, ``C0`` transposed, probed forward;
- ``hks``: for the same variants, the search on the HKS fit with its own confidence check: the
  refined maps in the check's order (the winner first), so "probe only its winner" replays too.

Every forward probe records its confidence, error ``e`` and mirrored error ``s`` (study only) and
CPU seconds (a probe of an identical ``C0`` is reused, not re-run); each inner search its CPU seconds
without the probes. ``auto_escalation_cheap_report.py`` replays the rules. Training shapes only.

    python benchmarks/auto_escalation_cheap.py results/esc13/auto_esc_cheap.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_local_scores import VARIANT

from corrkit import escalation as E
from corrkit import hypotheses as H
from corrkit.map_scores import probe_confidence
from corrkit.threads import blas_threads, set_thread_budget

VARIANTS = (("h32", 32, True), ("h8", 8, True), ("h8nt", 8, False))
SOURCES = ("auto12/auto_esc_fresh14.jsonl", "auto12/auto_esc_fresh15.jsonl", "auto12/auto_esc_sources.jsonl")


def escalating_pairs(below: float = 0.7) -> list[tuple[int, int]]:
    """The recorded training pairs whose kept confidence is below ``below``, in file order."""
    out: list[tuple[int, int]] = []
    for name in SOURCES:
        for line in (RESULTS / name).read_text().splitlines():
            r = json.loads(line) if line.strip() else None
            if r and r["kept"]["conf"] < below and tuple(r["pair"]) not in out:
                out.append(tuple(r["pair"]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    set_thread_budget(1)
    pairs = escalating_pairs()[: args.limit]
    print(f"{len(pairs)} escalating pairs", file=sys.stderr, flush=True)
    done, out = open_resumable(args.out)
    original = H.probe_map
    twist = H.TWIST_FINALISTS
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)
        probes: dict[bytes, dict] = {}  # forward probes by their C0
        maps: dict[bytes, np.ndarray] = {}
        spent = [0.0]  # CPU seconds in probes, subtracted from the searches' CPU

        def recording_probe(source, target, C0, seed=0, probe=None, _p=probes, _m=maps, _sc=sc, _M=M, _s=spent):
            key = np.ascontiguousarray(C0, float).tobytes()
            if source is _M and key in _m:
                return _m[key]
            c = time.process_time()
            p2p = original(source, target, C0, seed, probe)
            cpu = time.process_time() - c
            _s[0] += cpu
            if source is _M:
                _m[key] = p2p
                _p[key] = {"e": _sc.error(p2p), "s": _sc.sym_error(p2p), "cpu": cpu}
            return p2p

        def fwd(C0, _M=M, _N=N, _p=probes) -> dict:
            C0 = np.ascontiguousarray(C0, float)
            p2p = H.probe_map(_M, _N, C0)
            return {"conf": probe_confidence(_M, _N, p2p), **_p[C0.tobytes()]}

        H.probe_map = recording_probe
        try:
            with blas_threads(1):
                for s in (M, N):
                    s.eigenbasis(100)
                fit = H.DescriptorFit.build(M, N)
                info: dict = {}
                c = time.process_time()
                best, cands, _ = H.search_hypotheses(M, N, fit, VARIANT, info=info, escalate_below=0.0)
                cf = info["confidence"]
                k = cf["refined"][int(np.argmax(cf["confidence"]))]
                rec = {"pair": [i, j], "cross": subject(i) != subject(j), "search_cpu": time.process_time() - c,
                       "kept": {"index": k, **fwd(cands[k].C0)}, "confidence": cf, "reverse": {}, "hks": {}}
                rfit = E.reverse_fit(fit)
                c = time.process_time()
                hfit = H.DescriptorFit.build(M, N, descriptor="hks")
                rec["hks_fit_cpu"] = time.process_time() - c
                for name, hyp, tw in VARIANTS:
                    H.TWIST_FINALISTS = twist if tw else 1
                    try:
                        c, s0 = time.process_time(), spent[0]
                        rbest, rc, _ = H.search_hypotheses(N, M, rfit, VARIANT, hypotheses=hyp,
                                                           confidence_finalists=0, escalate_below=0.0)
                        rcpu = time.process_time() - c - (spent[0] - s0)
                        c, s0 = time.process_time(), spent[0]
                        hinfo: dict = {}
                        hbest, hc, _ = H.search_hypotheses(M, N, hfit, VARIANT, hypotheses=hyp, info=hinfo,
                                                           escalate_below=0.0)
                        hcpu = time.process_time() - c - (spent[0] - s0)
                    finally:
                        H.TWIST_FINALISTS = twist
                    order = [rbest] + [x for x in H.distinct_best(rc, E.ESCALATE_REVERSE + 1) if x != rbest]
                    rec["reverse"][name] = {"search_cpu": rcpu, "probes": [
                        {"index": x, **fwd(rc[x].C0.T)} for x in order[: E.ESCALATE_REVERSE]]}
                    hrec = hinfo["confidence"]
                    rec["hks"][name] = {"search_cpu": hcpu, "selected": hbest, "probes": [
                        {"index": x, **fwd(hc[x].C0)} for x in hrec["refined"]]}
        finally:
            H.probe_map = original
            H.TWIST_FINALISTS = twist
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()

        def fmt(ps):
            return " ".join(f"{p['e'] * 1e3:.0f}/{p['conf']:.3f}" for p in ps)

        print(f"[{n + 1}/{len(pairs)}] {i}-{j} kept {fmt([rec['kept']])} | "
              + " | ".join(f"{v} rev {fmt(rec['reverse'][v]['probes'])} hks {fmt(rec['hks'][v]['probes'])}"
                           for v, _, _ in VARIANTS) + f" {rec['seconds']:.0f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
