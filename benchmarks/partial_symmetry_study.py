"""Whole-body flips of partial targets with few landmarks: more start hypotheses from the full shape's symmetries.

For each random training pair (source i, target j cut by ``partial_shapes.cut``) that keeps
``--only-landmarks`` landmarks, one JSON line per start hypothesis:

- ``anchors``, ``mirror``: the product's (:func:`corrkit.partial_select.start_hypotheses`);
- ``sym<signs>``: the grown anchors composed with a near-symmetry of the complete full shape
  (:func:`partial_spectral.full_symmetries`: sign priors on eigenfunctions 2-6 and coarse
  ZoomOut on the full shape against itself, kept below a geodesic distortion), at most ``--syms``;
- with ``--signs N``: the N best coarse spectral sign hypotheses of the part
  (:func:`partial_spectral.ranked_sign_hypotheses`).

Each is refined by the product's cheap partial IFM (:func:`corrkit.partial_select.cheaply_refined`,
the ratio read off its map) and scored (:func:`corrkit.partial_select.map_score`; the product
picks the least score). Kept: the start's and the cheap result's error on the kept part (ground
truth), score, distortion, side agreement, the landmark residual of the cheap result, and its
``flip`` error (the error of the map composed with the source's own left-right symmetry: small when
the map is a whole-body flip). With ``--refine``, partial-aware IFM (the product's settings) runs
from the starts that the product's rule and the new rule pick.

    python benchmarks/partial_symmetry_study.py --pairs 100 --only-landmarks 2 --refine \\
        --out benchmarks/results/partial_symmetry_train_lm2.jsonl
    python benchmarks/partial_symmetry_study.py --report benchmarks/results/partial_symmetry_train_lm2.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import partial_shapes  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402

#: Landmark residual weights of the candidate rules (score + w * residual / sqrt(area)).
RESIDUAL_WEIGHTS = (0.0, 0.1, 0.3, 1.0)


def landmark_residual(full, land: np.ndarray, lm_part: np.ndarray, lm_full: np.ndarray) -> float:
    """Mean Euclidean distance (unit sqrt(area) of the full shape) from each part landmark's match to its landmark."""
    d = np.linalg.norm(full.vertices[land[lm_part]] - full.vertices[lm_full], axis=1)
    return float(d.mean() / np.sqrt(full.area))


def run_pair(i: int, j: int, evaluator, syms: int, signs: int, refine: bool) -> list[dict]:
    """The records of every hypothesis of the pair (source i, cut of target j)."""
    from partial_spectral import full_symmetries, ranked_sign_hypotheses

    from corrkit.partial import Partiality, map_area_ratio
    from corrkit.partial_init import RATIO_MARGIN
    from corrkit.partial_refine import init_from_map
    from corrkit.partial_select import MapDistortion, cheaply_refined, map_score, start_hypotheses
    from corrkit.pipeline import refine as run_refiner

    M, T, _, _, lm, gt, fraction = cut_target_pair(i, j)
    error = kept_error(evaluator, i, M, gt)
    lm_P, lm_F = lm[:, 1], lm[:, 0]

    def ratio_of(land):
        return min(map_area_ratio(T, M, np.arange(T.n_vertices), land) * (1 + RATIO_MARGIN), 1.0)

    t = time.perf_counter()
    hyps = [(h[0], h[1]) for h in start_hypotheses(T, M, lm_P, lm_F, 16, ("anchors", "mirror"))]
    t_base = time.perf_counter() - t
    t = time.perf_counter()
    found = full_symmetries(M)
    t_sym = time.perf_counter() - t
    land = hyps[0][1]
    hyps += [(name, sigma[land]) for name, sigma, _ in found[:max(0, syms)]]
    if signs:
        hyps += [(n, m) for n, m, _ in ranked_sign_hypotheses(T, M, land, lm_P, lm_F, ratio_of(land), signs)]
    # the source's own left-right symmetry (lowest distortion) tells whole-body flips in the records
    flip = found[0][1] if found else np.arange(M.n_vertices)
    scorer = MapDistortion(T, M, lm_part=lm_P, lm_full=lm_F)
    out = []
    for name, start in hyps:
        t = time.perf_counter()
        ratio = ratio_of(start)
        cheap = cheaply_refined(M, T, start, lm, ratio, 30)
        score, dist, orient = map_score(scorer, cheap)
        rec = {"hypothesis": name, "cut": partial_shapes.CUT, "cut_seed": partial_shapes.CUT_SEED,
               "source": i, "target": j, "fraction": fraction,
               "landmarks": int(len(lm)), "init": error(start), "ratio": ratio, "cheap_error": error(cheap),
               "cheap_flip": error(flip[cheap]), "cheap_score": score, "cheap_distortion": dist,
               "cheap_orient": orient, "cheap_residual": landmark_residual(M, cheap, lm_P, lm_F),
               "start_residual": landmark_residual(M, start, lm_P, lm_F), "cheap_s": time.perf_counter() - t,
               "base_s": t_base, "sym_s": t_sym, "symmetries": [[n, d] for n, _, d in found]}
        out.append(rec)
    if refine:
        picks = {_pick(out, w)["hypothesis"] for w in RESIDUAL_WEIGHTS} | {_pick(out, 0.0, base=True)["hypothesis"]}
        for rec, (name, start) in zip(out, hyps, strict=True):
            if name not in picks:
                continue
            t = time.perf_counter()
            init = init_from_map(M, T, start, Partiality("target", rec["ratio"]), 30, lm)
            final = None
            for st in run_refiner(M, T, init, "ifm", {"partial": "target", "partial_ratio": rec["ratio"]}):
                final = st
            rec.update(mean=error(final.p2p), flip=error(flip[final.p2p]), seconds=time.perf_counter() - t)
    return out


def _pick(hs: list[dict], w: float, base: bool = False) -> dict:
    """The hypothesis of least cheap score + ``w`` x landmark residual (``base``: the product's two only)."""
    if base:
        hs = [h for h in hs if h["hypothesis"] in ("anchors", "mirror")]
    return min(hs, key=lambda h: h["cheap_score"] + w * h["cheap_residual"])


def report(path: str) -> None:
    """Print each pair's hypotheses and the rules' mean errors (kept part, x 1000)."""
    pairs = partial_shapes.records_by_pair(path)
    res: dict = {}
    for key, hs in sorted(pairs.items()):
        base = _pick(hs, 0.0, base=True)
        line = {"product (anchors or mirror, cheap score): IFM": base.get("mean", np.nan),
                "product: cheap": base["cheap_error"],
                "oracle of the cheap results": min(h["cheap_error"] for h in hs),
                "oracle of the product's two, cheap": min(h["cheap_error"] for h in hs
                                                         if h["hypothesis"] in ("anchors", "mirror"))}
        for w in RESIDUAL_WEIGHTS:
            p = _pick(hs, w)
            line[f"all, score + {w} residual: cheap"] = p["cheap_error"]
            line[f"all, score + {w} residual: IFM"] = p.get("mean", np.nan)
        flipped = base["cheap_flip"] < base["cheap_error"]
        print(f"{key[0]:02d}->{key[1]:02d} lm {base['landmarks']} product {1000 * base.get('mean', np.nan):5.1f}"
              f"{' FLIP' if flipped else ''} | " + " ".join(
                  f"{h['hypothesis']}:{1000 * h['init']:.0f}>{1000 * h['cheap_error']:.0f}"
                  f"(f{1000 * h['cheap_flip']:.0f})/{h['cheap_score']:.3f}/{h['cheap_orient']:.2f}"
                  + (f">{1000 * h['mean']:.0f}" if "mean" in h else "") for h in hs))
        for k, v in line.items():
            res.setdefault(k, []).append(v)
    print(f"{len(pairs)} pairs")
    for k, v in res.items():
        v = np.array(v, float)
        print(f"{k:60s} {1000 * np.nanmean(v):6.1f}  (n={int(np.isfinite(v).sum())})")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=100, help="first N random training pairs (ifm_common.train_pairs)")
    ap.add_argument("--skip", type=int, default=0)
    ap.add_argument("--only-landmarks", type=int, default=2, help="only cuts keeping this many landmarks (0: all)")
    ap.add_argument("--syms", type=int, default=3, help="at most this many symmetry hypotheses")
    ap.add_argument("--signs", type=int, default=0, help="this many coarse spectral sign hypotheses")
    ap.add_argument("--refine", action="store_true", help="full IFM from the starts the rules pick")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--cut-seed", type=int, default=0, help="other cuts of the same shapes (partial_shapes.CUT_SEED)")
    ap.add_argument("--out")
    ap.add_argument("--report")
    args = ap.parse_args(argv)
    if args.report:
        report(args.report)
        return
    partial_shapes.CUT = args.cut
    partial_shapes.CUT_SEED = args.cut_seed
    evaluator = ic.Evaluator()

    def describe(recs: list[dict]) -> str:
        return " ".join(
            f"{r['hypothesis']}:{1000 * r['init']:.0f}>{1000 * r['cheap_error']:.0f}(f{1000 * r['cheap_flip']:.0f})"
            f"/{r['cheap_score']:.3f}/r{r['cheap_residual']:.3f}"
            + (f">{1000 * r['mean']:.0f}" if "mean" in r else "") for r in recs)

    partial_shapes.run_training_cuts(
        args, lambda i, j: run_pair(i, j, evaluator, args.syms, args.signs, args.refine), describe)


if __name__ == "__main__":
    main()
