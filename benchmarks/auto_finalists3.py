"""Issue 16, round 11: three finalists in the confidence check against two, on fresh training pairs.

Round 10 (docs/studies/auto10.md) adopted the confidence check with ``confidence_finalists=2``: the
winner of the search is refined by the probe (IFM*) and, when its mean confidence is below
``CONFIDENCE_THRESHOLD`` (0.8), the runner-up is refined too and the more confident map kept. Three
finalists went +15 -1 against the product on the recorded failures but were never run on fresh pairs.

Per pair this runs the product's search unchanged except ``confidence_finalists=3``, and records every
probe map (:func:`corrkit.hypotheses.probe_map` is wrapped, not changed): its ground-truth error ``e``
and mirrored error ``s`` (study only), its CPU and wall seconds. The search's own record gives the
refined candidates and their confidence values. The two rules differ only where the winner's
confidence is below the threshold, and both are replayed from one record
(``auto_finalists3_report.py``):

- 2 finalists: the more confident of the first two refined maps;
- 3 finalists: the most confident of the three (the search's own choice here).

The chosen map's error is its probe's error: the probe is the registry's IFM* with ``samples=500`` and
the search's seed, i.e. the map ``corrkit bench`` reports as IFM* (``--check N`` re-runs the bench's
IFM* for the first N pairs and records both errors to show it).

Pairs: ``--fresh N`` random training pairs (shapes 0-79, seed ``--seed``) excluding the 120 study pairs
and every pair recorded in any ``benchmarks/results/**/auto_*.jsonl`` (rounds 7-10, seeds 9, 10, 11).

    python benchmarks/auto_finalists3.py results/auto11/auto_fin3_fresh12.jsonl --fresh 300 --seed 12 --check 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from auto_common import RESULTS, Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_failset import failset_pairs
from auto_local_scores import VARIANT

from corrkit import hypotheses as H
from corrkit.maps import InitialMap
from corrkit.threads import blas_threads, set_thread_budget


def recorded_pairs() -> set[tuple[int, int]]:
    """Every training pair in a recorded study file (``auto_*.jsonl`` under ``RESULTS``, temp files left out)."""
    out: set[tuple[int, int]] = set()
    for path in RESULTS.rglob("auto_*.jsonl"):
        if ".corrkit-tmp-" in path.name or path.name.startswith("."):
            continue
        for line in path.read_text().splitlines():
            try:
                pair = json.loads(line).get("pair")
            except (json.JSONDecodeError, AttributeError):
                continue
            if isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, int) for x in pair):
                out.add(tuple(sorted(pair)))
    return out


def main() -> None:
    from corrkit.bench import parse_methods, run_method

    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--fresh", type=int, default=300)
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--finalists", type=int, default=3)
    ap.add_argument("--check", type=int, default=0, help="re-run the bench's IFM* on the first N pairs")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    set_thread_budget(1)
    exclude = recorded_pairs()
    pairs = failset_pairs(args.fresh, args.seed, exclude)
    assert not set(pairs) & exclude
    print(f"{len(exclude)} recorded pairs excluded; {sum(subject(i) != subject(j) for i, j in pairs)} of "
          f"{len(pairs)} across subjects", file=sys.stderr, flush=True)
    pairs = pairs[: args.limit]
    (ifm,) = parse_methods("ifm:samples=500")
    done, out = open_resumable(args.out)
    original = H.probe_map
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)
        probes: list[dict] = []

        def recording_probe(source, target, C0, seed=0, probe=None, _probes=probes, _sc=sc):
            c, w = time.process_time(), time.perf_counter()
            p2p = original(source, target, C0, seed, probe)
            _probes.append({"e": _sc.error(p2p), "s": _sc.sym_error(p2p),
                            "cpu": time.process_time() - c, "wall": time.perf_counter() - w})
            return p2p

        H.probe_map = recording_probe
        try:
            with blas_threads(1):
                for s in (M, N):
                    s.eigenbasis(100)
                info: dict = {}
                c, w = time.process_time(), time.perf_counter()
                best, cands, timings = H.search_hypotheses(M, N, H.DescriptorFit.build(M, N), VARIANT,
                                                           confidence_finalists=args.finalists, info=info)
                cpu, wall = time.process_time() - c, time.perf_counter() - w
        finally:
            H.probe_map = original
        rec_cf = info["confidence"]
        assert len(probes) == len(rec_cf["refined"]), (probes, rec_cf)
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best,
               "refined": rec_cf["refined"], "confidence": rec_cf["confidence"], "rescue": rec_cf["rescue"],
               "labels": [cands[k].label for k in rec_cf["refined"]], "probes": probes, "timings": timings,
               "search_cpu": cpu, "search_wall": wall}
        if n < args.check:
            p2p, _, _ = run_method(ifm, M, N, InitialMap(cands[best].C0))
            rec["check_ifm_e"] = sc.error(p2p)
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()
        msg = " ".join(f"{p['e'] * 1e3:.0f}/{v:.3f}" for p, v in zip(probes, rec_cf["confidence"], strict=True))
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} {msg} sel={best} {rec['seconds']:.1f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
