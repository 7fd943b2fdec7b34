"""Branching the grown anchors of a 2-landmark partial start at a far anchor (round 15, training cuts only).

With two landmarks close together on the body's midline (the head's top and the chin, as on the
test's shape-87 cuts), the distances to them are nearly the same at a point and at its left-right
mirror image, and the side terms fade far from them. :func:`corrkit.partial_init.grown_anchors`
then places its first far anchors (feet, hands) on either side, and every later round builds on
that choice: the failures of ``plane15_flips.py`` have the legs matched turned or swapped.

Here the growth branches: at round ``b`` (0-based: the ``b``-th grown anchor), the new anchor's
match ``f`` is replaced by its *second mode*: the full vertex nearest in the current coordinates
among those geodesically farther than :data:`corrkit.partial_init.SECOND_MODE` (sqrt(area) of the full shape) from
``f``; the growth then goes on as usual. Each branch and the product's hypotheses (anchors, mirror)
are refined cheaply and scored by the product's score (:func:`corrkit.partial_select.map_score`);
one JSON line per cut records every hypothesis's error (start, cheap), score, distortion and
orientation, and the full IFM result of the product's pick and of the new pick.

    python benchmarks/plane15_branch.py --from benchmarks/results/plane15/flips_seed87_train.jsonl \
        --out benchmarks/results/plane15/branch_seed87_train.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import kept_error  # noqa: E402
from plane15_flips import cut_pair  # noqa: E402


def branched_anchors(part, full, lm_part, lm_full, branch: int) -> np.ndarray:
    """The ``part -> full`` vertex map of :func:`corrkit.partial_init.grown_anchors` with the
    ``branch``-th grown anchor's match replaced by its second mode (the product's ``branch``; this
    script's own copy of the growth until round 16)."""
    from corrkit.maps import nearest_neighbors
    from corrkit.partial_init import grown_anchors

    X_P, X_F, _, _ = grown_anchors(part, full, lm_part, lm_full, branch=branch)
    return nearest_neighbors(X_P, X_F)


def run_cut(i: int, t: int, seed: int, evaluator, branches: int, full_ifm: bool) -> dict:
    from corrkit.partial import Partiality, map_area_ratio
    from corrkit.partial_init import RATIO_MARGIN
    from corrkit.partial_refine import init_from_map
    from corrkit.partial_select import MapDistortion, cheaply_refined, map_score, start_hypotheses
    from corrkit.pipeline import refine as run_refiner

    M, T, lm, gt, fraction = cut_pair(i, t, seed)
    error = kept_error(evaluator, i, M, gt)
    lm_P, lm_F = lm[:, 1], lm[:, 0]
    t0 = time.perf_counter()
    hyps = [(h[0], h[1]) for h in start_hypotheses(T, M, lm_P, lm_F, 16, ("anchors", "mirror"))]
    hyps += [(f"branch{b}", branched_anchors(T, M, lm_P, lm_F, b)) for b in range(branches)]
    scorer = MapDistortion(T, M, lm_part=lm_P, lm_full=lm_F)
    rows, cheap_maps = [], []
    for name, start in hyps:
        ratio = min(map_area_ratio(T, M, np.arange(T.n_vertices), start) * (1 + RATIO_MARGIN), 1.0)
        cheap = cheaply_refined(M, T, start, lm, ratio, 30)
        score, dist, orient = map_score(scorer, cheap)
        rows.append({"name": name, "start": error(start), "cheap": error(cheap), "score": score,
                     "distortion": dist, "orientation": orient, "ratio": ratio})
        cheap_maps.append(start)
    rec = {"source": i, "target": t, "seed": seed, "landmarks": int(len(lm)), "hypotheses": rows,
           "seconds": time.perf_counter() - t0}
    product = int(np.argmin([r["score"] for r in rows[:2]]))
    new = int(np.argmin([r["score"] for r in rows]))
    rec.update(product_pick=rows[product]["name"], new_pick=rows[new]["name"])
    if full_ifm:
        for key, h in (("product_final", product), ("new_final", new)):
            if key == "new_final" and new == product:
                rec[key] = rec["product_final"]
                continue
            ratio = rows[h]["ratio"]
            init = init_from_map(M, T, cheap_maps[h], Partiality("target", ratio), 30, lm)
            final = None
            for st in run_refiner(M, T, init, "ifm", {"partial": "target", "partial_ratio": ratio}):
                final = st
            rec[key] = error(final.p2p)
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="source", required=True, help="plane15_flips.py records (the cuts to run)")
    ap.add_argument("--branches", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="run full IFM from the product's and the new pick")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    evaluator = ic.Evaluator()
    for r in ic.pending_records(args.source, out):
        key = ic.pair_seed(r)
        rec = run_cut(*key, evaluator, args.branches, args.full)
        ic.append_record(rec, out)
        print(f"{key} product {r['mean'] * 1000:.0f} | " + " ".join(
            f"{h['name']}:{1000 * h['start']:.0f}>{1000 * h['cheap']:.0f}/{h['score']:.3f}/{h['orientation']:.2f}"
            for h in rec["hypotheses"]) + f" | pick {rec['new_pick']}"
            + (f" final {1000 * rec['product_final']:.0f} -> {1000 * rec['new_final']:.0f}" if args.full else ""),
            flush=True)


if __name__ == "__main__":
    main()
