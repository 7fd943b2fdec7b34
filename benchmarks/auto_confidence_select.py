"""Issue 16, round 10: the correction loop's confidence as a selector in the hypothesis search (training only).

The issue names "the confidence of the correction-loop issue" (:func:`corrkit.confidence.map_confidence`)
as one selection criterion; no earlier round tried it. Its model now has a fold-over signal (the share
of a one-ring's image whose orientation is flipped), which a mirrored or scrambled map should show.

Per pair this runs the product's search (:func:`corrkit.hypotheses.search_hypotheses`, defaults), takes
its ``--finalists`` best distinct candidates by their final score (the twist re-ranked one first: the
product's choice), and records for each

- its dense coarse map (``C`` after the coarse ZoomOut, adjoint nearest neighbour on all vertices):
  ground-truth error ``e`` and mirrored error ``s`` (study only) and the confidence measurements
  below;
- for the first ``--refine`` finalists: the IFM* map (``ifm:samples=500``, as ``corrkit bench``) from
  the candidate's ``C0`` (what the product hands to the refiner), with the same measurements.

Confidence measurements of a dense map ``p2p`` (no ground truth): the model's mean confidence
``conf``, the share of vertices above 0.5 ``conf_share``, the means of the model's smoothed inputs
(``distortion``, ``residual``, ``commute``, ``fold`` beyond 0.5), the raw mean fold share ``fold_raw``,
and ``cheap``: the model's value without the geodesic distortion term (the terms that cost no geodesic
solve; the same coefficients), with their seconds. The rules (rank the finalists by one of them, or
the rescue: refine the runner-up when the winner's IFM* confidence is below a threshold and keep the
more confident map) are replayed offline by ``auto_confidence_report.py``.

Pairs: ``--fresh N`` random training pairs (seed ``--seed``) excluding every recorded pair
(``--exclude`` files), as round 9; or ``--from-records`` (the replayed product failures and
``--successes`` recorded successes, :func:`auto_coarse_variants.record_pairs`).

    python benchmarks/auto_confidence_select.py results/auto10/auto_conf_fresh11.jsonl --fresh 300 --seed 11 \\
        --exclude results/auto_failset.jsonl results/auto_failset_study120.jsonl results/auto_failset_fresh8.jsonl \\
        results/auto_coarse_fresh9.jsonl results/auto_coarse_fresh10.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_local_scores import VARIANT

from corrkit import confidence as cf
from corrkit import hypotheses as H
from corrkit.map_scores import probe_model
from corrkit.maps import InitialMap, fmap_to_p2p
from corrkit.threads import blas_threads, set_thread_budget

NAMES = ("distortion", "residual", "commute", "fold")


def measure(M, N, p2p: np.ndarray, geodesic: bool = True) -> dict:
    """Ground-truth-free confidence measurements of the dense map ``p2p`` (see the module docstring).

    ``geodesic=False`` leaves out the distortion term (and ``conf``, ``conf_share``)."""
    t = time.perf_counter()
    raw = cf.confidence_features(M, N, p2p, None, which=("residual", "commute", "fold"))
    t_cheap = time.perf_counter() - t
    t = time.perf_counter()
    if geodesic:
        raw.update(cf.confidence_features(M, N, p2p, None, which=("distortion",)))
    t_dist = time.perf_counter() - t
    inputs = cf.model_inputs(N, raw)
    cheap = probe_model()(inputs)
    out = {"cheap": float(cheap.mean()), "fold_raw": float(raw["fold"].mean()), "t_cheap": t_cheap, "t_dist": t_dist}
    if geodesic:
        conf = cf.MODEL(inputs)
        out.update({"conf": float(conf.mean()), "conf_share": float((conf > 0.5).mean())})
    out.update({k: float(inputs[k].mean()) for k in NAMES if k in inputs})
    return out


def main() -> None:
    from auto_coarse_variants import study_pairs

    from corrkit.bench import parse_methods, run_method

    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--fresh", type=int, default=0)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--exclude", nargs="*", default=[])
    ap.add_argument("--from-records", nargs="*", default=None)
    ap.add_argument("--successes", type=int, default=30)
    ap.add_argument("--finalists", type=int, default=3)
    ap.add_argument("--refine", type=int, default=2, help="IFM* of this many finalists")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--cheap-only", action="store_true", help="no geodesic distortion term (faster)")
    args = ap.parse_args()
    set_thread_budget(1)
    pairs = study_pairs(args)
    (ifm,) = parse_methods("ifm:samples=500")
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)
        with blas_threads(1):
            for s in (M, N):
                s.eigenbasis(100)
            t = time.perf_counter()
            best, cands, timings = H.search_hypotheses(M, N, H.DescriptorFit.build(M, N), VARIANT)
            t_search = time.perf_counter() - t
            top = H.distinct_best(cands, args.finalists)
            assert top[0] == best or cands[top[0]].score == cands[best].score
            t = time.perf_counter()
            cf.smooth_signals(N, {"prepare": np.zeros(N.n_vertices)})  # as PairSession.prepare_confidence
            if not args.cheap_only:
                cf.confidence_features(M, N, np.arange(N.n_vertices) % M.n_vertices, None, which=("distortion",))
            t_prepare = time.perf_counter() - t
            rows = []
            for r, idx in enumerate(top):
                c = cands[idx]
                k = min(c.C.shape)
                p = fmap_to_p2p(c.C, M.eigenbasis(k)[1], N.eigenbasis(k)[1], "adjoint")
                row = {"index": idx, "label": c.label, "score": c.score, "twist": c.scores.get("twist"),
                       "e": sc.error(p), "s": sc.sym_error(p), "coarse": measure(M, N, p, not args.cheap_only)}
                if r < args.refine:
                    t = time.perf_counter()
                    p2p, _, _ = run_method(ifm, M, N, InitialMap(c.C0))
                    row["ifm"] = {"e": sc.error(p2p), "s": sc.sym_error(p2p), "seconds": time.perf_counter() - t}
                    row["ifm"].update(measure(M, N, p2p, not args.cheap_only))
                rows.append(row)
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best, "finalists": rows,
               "timings": timings, "search_seconds": t_search, "prepare_seconds": t_prepare,
               "seconds": time.perf_counter() - t0}
        out.write(json.dumps(rec) + "\n")
        out.flush()
        msg = " ".join(f"{x['e'] * 1e3:.0f}/{x['coarse']['cheap']:.2f}"
                       + (f"->{x['ifm']['e'] * 1e3:.0f}/{x['ifm']['cheap']:.2f}" if "ifm" in x else "") for x in rows)
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} {msg} {rec['seconds']:.1f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
