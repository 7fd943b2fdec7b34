"""Fully spectral partial matching (Litany et al. 2017, :mod:`corrkit.experimental.fspm`) against the product.

On FAUST_r training pairs (``ifm_common.train_pairs``), the target cut by the benchmark's plane
(``partial_shapes.cut``), in one run per cut, each variant's error on the kept part (1e-3 sqrt(area) in
the printout, sqrt(area) in the records) of its start (``init``) and after the product's partial-aware
IFM from that start (``mean``), and the seconds of each:

- ``product``: ``run_match(fmap partial=auto, ifm partial=auto)`` (with landmarks: the landmark-geodesic
  start with grown anchors and scored hypotheses; without: the PFM fit);
- ``fspm``: the latent-basis fit from WKS and landmark WKS of the landmarks left on the cut (the paper's
  setting: descriptors only), then IFM;
- ``fspm_anchors`` (with landmarks): the same fit from the product's grown anchors
  (:func:`corrkit.partial_init.grown_anchors`) with landmark WKS and geodesic Gaussians of the anchors
  (``geodesic=3``), then IFM.

IFM from an FSPM start is run as the product runs it from its own start: the area ratio read off the
start (:func:`corrkit.partial.map_area_ratio`, raised by ``RATIO_MARGIN``), ``init_from_map``, then
``ifm`` with ``partial=target``. The FSPM fit itself uses the measured area ratio of the two meshes.
``--no-landmarks``: every variant without landmarks (``fspm_anchors`` is skipped). ``product_target``
(not in the default list): the product with ``partial=target`` named, for the cuts that ``auto`` missed
(``--only-pairs``).

    python benchmarks/partial_fspm.py --pairs 100 --only-landmarks 2 \\
        --out benchmarks/results/partial_fspm_train_lm2.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error, run_training_cuts  # noqa: E402

VARIANTS = ("product", "fspm", "fspm_anchors")  # also "product_target": the product told partial=target
EVALUATOR = ic.Evaluator()


def refine_from(M, T, land: np.ndarray, lm: np.ndarray):
    """The product's partial IFM from the start ``land`` (cut vertex -> source vertex): its final map."""
    from corrkit.partial import Partiality, map_area_ratio
    from corrkit.partial_init import RATIO_MARGIN
    from corrkit.partial_refine import init_from_map
    from corrkit.pipeline import refine

    ratio = min(map_area_ratio(T, M, np.arange(T.n_vertices), land) * (1 + RATIO_MARGIN), 1.0)
    init = init_from_map(M, T, land, Partiality("target", ratio), 30, lm)
    last = deque(refine(M, T, init, "ifm", {"partial": "target", "partial_ratio": ratio}), maxlen=1)[0]
    return last.p2p, ratio


def run_pair(i: int, j: int, variants, use_landmarks: bool) -> list[dict]:
    """One record per variant for source i against the cut of target j."""
    from corrkit.experimental.fspm import fspm_part_to_full
    from corrkit.partial_init import grown_anchors
    from corrkit.pipeline import run_match

    M, T, _, _, lm, gt, fraction = cut_target_pair(i, j)
    n_lm = int(len(lm))
    if not use_landmarks:
        lm = lm[:0]
    error = kept_error(EVALUATOR, i, M, gt)
    r = float(T.area / M.area)
    recs = []
    for v in variants:
        if v == "fspm_anchors" and not len(lm):
            continue
        rec = {"variant": v, "source": i, "target": j, "fraction": fraction, "landmarks": n_lm,
               "used_landmarks": int(len(lm))}
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if v in ("product", "product_target"):
                mode = {"partial": "auto" if v == "product" else "target"}
                res = run_match(M, T, lm, "fmap", mode, "ifm", mode, threads=1)
                rec.update(init=error(res.init.p2p), mean=error(res.p2p), start=res.init.info.get("start"),
                           seconds=time.perf_counter() - t)
            else:
                if v == "fspm":
                    args = (lm[:, 1], lm[:, 0]) if len(lm) else (None, None)
                    land, fit = fspm_part_to_full(T, M, r, 30, *args)
                else:
                    _, _, a_P, a_F = grown_anchors(T, M, lm[:, 1], lm[:, 0])
                    land, fit = fspm_part_to_full(T, M, r, 30, a_P, a_F, geodesic=3.0)
                start_s = time.perf_counter() - t
                p2p, ratio = refine_from(M, T, land, lm)
                rec.update(init=error(land), mean=error(p2p), ratio=ratio, start_s=start_s,
                           fit_s=fit.seconds, seconds=time.perf_counter() - t)
        recs.append(rec)
    return recs


def describe(recs: list[dict]) -> str:
    """``variant init -> mean (seconds)`` per record, in 1e-3 sqrt(area)."""
    return " | ".join(f"{r['variant']} {1000 * r['init']:.1f} -> {1000 * r['mean']:.1f} ({r['seconds']:.0f} s)"
                      for r in recs)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=100, help="first N random training pairs")
    ap.add_argument("--skip", type=int, default=0, help="skip the first N of them")
    ap.add_argument("--only-landmarks", type=int, default=0, help="only cuts keeping this many landmarks (0: all)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--no-landmarks", action="store_true", help="run every variant without landmarks")
    ap.add_argument("--only-pairs", default="", help="'i-j,i-j': these training pairs only (no filter, no resume)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    variants = args.variants.split(",")
    if args.only_pairs:
        from corrkit.threads import set_thread_budget

        set_thread_budget(1)
        for item in args.only_pairs.split(","):
            i, j = map(int, item.split("-"))
            recs = run_pair(i, j, variants, not args.no_landmarks)
            for rec in recs:
                ic.emit_record(rec, args.out)
        return
    run_training_cuts(args, lambda i, j: run_pair(i, j, variants, not args.no_landmarks), describe)


if __name__ == "__main__":
    main()
