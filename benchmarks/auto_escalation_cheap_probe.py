"""Issue 16, round 13 (esc13): the escalation's maps probed by a cheaper probe, on its escalating training pairs.

The probes (IFM* on 500 samples up to k = 100, from each extra ``C0``) are 62 % of the escalation's
CPU on ``results/esc13/auto_esc_cheap.jsonl``. Here, on the same pairs (``auto_escalation_cheap.py``'s
set), the product's extra maps are probed by cheaper IFM* settings (``PROBES``) and so is the kept map
(its confidence must come from the same probe to be compared with theirs); ``product`` is the
product's probe, for a cost measured in the same run and a check against the other record:

- ``kept``: the product's kept map (escalation off);
- ``reverse``: the reverse search's best 3 distinct finalists (the product's, ``C0`` transposed);
- ``hks``: the HKS search without its check: its winner and the next distinct candidate (the two its
  check would refine; the runner-up only below 0.8, which the replay applies).

Per probe setting and map: confidence, error ``e``, CPU; per search its CPU. Training shapes only.

    python benchmarks/auto_escalation_cheap_probe.py results/esc13/auto_esc_cheap_probe.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, geodesics, open_resumable, pending_pairs
from auto_escalation_cheap import escalating_pairs
from auto_local_scores import VARIANT

from corrkit import escalation as E
from corrkit import hypotheses as H
from corrkit.map_scores import probe_confidence
from corrkit.threads import blas_threads, set_thread_budget

PROBES = {"product": H.CONFIDENCE_PROBE, "s250k60": ("ifm", {"samples": 250, "k_max": 60}),
          "s500k60": ("ifm", {"samples": 500, "k_max": 60})}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    set_thread_budget(1)
    pairs = escalating_pairs()[: args.limit]
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)

        def probe(C0, name, _M=M, _N=N, _sc=sc) -> dict:
            c = time.process_time()
            p2p = H.probe_map(_M, _N, np.ascontiguousarray(C0, float), 0, PROBES[name])
            conf = probe_confidence(_M, _N, p2p)
            return {"conf": conf, "e": _sc.error(p2p), "cpu": time.process_time() - c}

        with blas_threads(1):
            for s in (M, N):
                s.eigenbasis(100)
            fit = H.DescriptorFit.build(M, N)
            info: dict = {}
            best, cands, _ = H.search_hypotheses(M, N, fit, VARIANT, info=info, escalate_below=0.0)
            cf = info["confidence"]
            k = cf["refined"][int(np.argmax(cf["confidence"]))]
            c = time.process_time()
            rbest, rc, _ = H.search_hypotheses(N, M, E.reverse_fit(fit), VARIANT, confidence_finalists=0,
                                               escalate_below=0.0)
            rcpu = time.process_time() - c
            order = [rbest] + [x for x in H.distinct_best(rc, E.ESCALATE_REVERSE + 1) if x != rbest]
            c = time.process_time()
            hfit = H.DescriptorFit.build(M, N, descriptor="hks")
            hfit_cpu = time.process_time() - c
            c = time.process_time()
            hbest, hc, _ = H.search_hypotheses(M, N, hfit, VARIANT, confidence_finalists=0, escalate_below=0.0)
            hcpu = time.process_time() - c
            horder = [hbest] + [x for x in H.distinct_best(hc, 3)
                                if hc[x].q.tobytes() != hc[hbest].q.tobytes()][:1]
            rec = {"pair": [i, j], "kept_conf500": float(max(cf["confidence"])), "kept_index": k,
                   "reverse_order": order[: E.ESCALATE_REVERSE], "hks_order": horder,
                   "reverse_search_cpu": rcpu, "hks_fit_cpu": hfit_cpu, "hks_search_cpu": hcpu, "probes": {}}
            for name in PROBES:
                rec["probes"][name] = {"kept": probe(cands[k].C0, name),
                                       "reverse": [probe(rc[x].C0.T, name) for x in order[: E.ESCALATE_REVERSE]],
                                       "hks": [probe(hc[x].C0, name) for x in horder]}
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()

        def fmt(ps):
            return " ".join(f"{p['e'] * 1e3:.0f}/{p['conf']:.3f}" for p in ps)

        print(f"[{n + 1}/{len(pairs)}] {i}-{j} " + " | ".join(
            f"{name} kept {fmt([v['kept']])} rev {fmt(v['reverse'])} hks {fmt(v['hks'])}"
            for name, v in rec["probes"].items()) + f" {rec['seconds']:.0f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
