"""The landmark start of a partial target on training cuts: variants of the initial map (issue 14).

For each random training pair (source i, target j cut by ``partial_shapes.cut``), one JSON line per
variant with the start's error on the kept part (``init``) and, with ``--refine``, partial-aware IFM's
error from that start (``mean``). Variants:

- ``base``: :func:`corrkit.partial_init.geodesic_coordinates` and nearest neighbours (the default
  before this study);
- ``anchors``: :func:`corrkit.partial_init.grown_anchors` (confident matches far from the landmarks
  become extra landmarks, then re-match);
- ``wks=W``: the base coordinates with ``W`` times the part's common-grid WKS appended;
- parameters after ``anchors:`` (``anchors:rounds=6,cycle=2``) are passed to ``grown_anchors``;
  ``pin=1`` also hands the grown anchors to IFM as landmarks.

Removed options of ``grown_anchors`` that did not win, whose rows stay in the records:
``all_sides=1`` (side terms for every pair of anchors; the ``anchors`` and ``anchors:rounds=N``
rows without ``all_sides=0`` ran that way, ``anchors`` with 4 rounds), ``distinct=`` (a ratio
test on each new anchor against the best match far from it) and ``guard=`` (an anchor taken
back when the map's residual in the given landmarks' own coordinates grew).

    python benchmarks/partial_start_study.py --pairs 40 --only-landmarks 2 --variants 'base;anchors' \\
        --out benchmarks/results/partial_start_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import partial_shapes  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402


def pair_data(i: int, j: int):
    """``(M, T, lm [source, cut], gt original source vertex per cut vertex (-1 none), fraction)``."""
    M, T, _, _, lm, gt, fraction = cut_target_pair(i, j)
    return M, T, lm, gt, fraction


def parse(spec: str) -> dict:
    """``a=1,b=x`` -> ``{'a': 1, 'b': 'x'}``."""
    out: dict = {}
    for item in filter(None, spec.split(",")):
        key, value = item.split("=")
        try:
            out[key] = float(value) if "." in value else int(value)
        except ValueError:
            out[key] = value
    return out


def start_map(variant: str, M, T, lm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The start's map, cut vertex -> source vertex, for ``variant``, and the landmarks for IFM.

    ``anchors:...,pin=1`` hands the grown anchors to IFM as landmarks.
    """
    from corrkit.maps import nearest_neighbors
    from corrkit.partial import detect_partiality
    from corrkit.partial_init import common_wks, geodesic_coordinates, grown_anchors

    name, _, spec = variant.partition(":")
    if name == "anchors":
        params = parse(spec)
        pin = params.pop("pin", 0)
        X_P, X_F, a_P, a_F = grown_anchors(T, M, lm[:, 1], lm[:, 0], **params)
        return nearest_neighbors(X_P, X_F), (np.stack([a_F, a_P], axis=1) if pin else lm)
    X_P, X_F = geodesic_coordinates(T, M, lm[:, 1], lm[:, 0])
    if name.startswith("wks="):
        w = float(name.split("=")[1]) * float(np.median(np.abs(X_F[:, : len(lm)])))
        part = detect_partiality(M, T, "target")
        from corrkit.partial import common_scale

        S, P = common_scale(M, T, part)
        d_S, d_P = common_wks(S, P, None, None, part, {"descriptor_k": 60, "n_descriptors": 60, "subsample": 3})
        X_P = np.hstack([X_P, w * d_P / np.sqrt(d_P.shape[1])])
        X_F = np.hstack([X_F, w * d_S / np.sqrt(d_S.shape[1])])
    return nearest_neighbors(X_P, X_F), lm


def run(variant: str, i: int, j: int, evaluator, refine: bool) -> dict:
    from corrkit.partial import Partiality, detect_partiality, map_area_ratio
    from corrkit.partial_init import RATIO_MARGIN
    from corrkit.partial_refine import init_from_map
    from corrkit.pipeline import refine as run_refiner

    M, T, lm, gt, fraction = pair_data(i, j)
    error = kept_error(evaluator, i, M, gt)

    t = time.perf_counter()
    land, lm_ifm = start_map(variant, M, T, lm)
    rec = {"variant": variant, "cut": partial_shapes.CUT, "source": i, "target": j, "fraction": fraction,
           "landmarks": int(len(lm)),
           "init": error(land), "start_s": time.perf_counter() - t}
    if refine:
        ratio = min(map_area_ratio(T, M, np.arange(T.n_vertices), land) * (1 + RATIO_MARGIN), 1.0)
        detect_partiality(M, T, "target")
        init = init_from_map(M, T, land, Partiality("target", ratio), 30, lm_ifm)
        last = deque(run_refiner(M, T, init, "ifm", {"partial": "target", "partial_ratio": ratio}), maxlen=1)[0]
        rec.update(mean=error(last.p2p), ratio=ratio, seconds=time.perf_counter() - t)
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=40, help="first N random training pairs (ifm_common.train_pairs)")
    ap.add_argument("--only-landmarks", type=int, default=0, help="only cuts keeping this many landmarks (0: all)")
    ap.add_argument("--variants", default="base,anchors", help="';'-separated variants")
    ap.add_argument("--refine", action="store_true", help="also run partial-aware IFM from each start")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    partial_shapes.CUT = args.cut
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    key = "refined" if args.refine else "start"
    done = set()
    if out.is_file():
        rows = map(json.loads, out.read_text().splitlines())
        done = {(r["variant"], r["source"], r["target"], "mean" in r) for r in rows}
    evaluator = ic.Evaluator()
    variants = args.variants.split(";")
    for i, j in ic.train_pairs(args.pairs):
        if args.only_landmarks and len(pair_data(i, j)[2]) != args.only_landmarks:
            continue
        for v in variants:
            if (v, i, j, key == "refined") in done:
                continue
            rec = run(v, i, j, evaluator, args.refine)
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            final = f" final {1000 * rec['mean']:6.1f}" if "mean" in rec else ""
            print(f"{v:30s} {i:03d}->{j:03d} lm {rec['landmarks']} init {1000 * rec['init']:6.1f}{final} "
                  f"{rec['start_s']:5.1f} s", flush=True)


if __name__ == "__main__":
    main()
