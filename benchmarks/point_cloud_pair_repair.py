"""Vertex clouds repaired from their partner: cut the neighbour pairs a first map stretches, match again.

For each FAUST_r pair (vertex clouds, 5 landmarks, IFM, ``partial=off``, as the ``vertices`` row of
benchmarks/point_clouds.py), the product's match is run first. Then, for each ``--stretch`` value,
both clouds are repaired from the other (:func:`cloud_repair_study.repair_pair`: neighbour pairs
whose images lie more than ``stretch`` partner spacings apart per own spacing are cut) and matched
again; ``--rounds 2`` repairs once more from the repaired match. ``oracle`` cuts the true
shortcuts instead (neighbour pairs whose mesh geodesic is over 3 x their length: the ceiling of any
cut rule). Each record has the error (as benchmarks/point_clouds.py), the number of pairs cut on
each shape and how many of them are true shortcuts (precision) and how many true shortcuts were
cut (recall), and the times.

    python benchmarks/point_cloud_pair_repair.py --pairs train:20 --stretch 4,8 \
        --out benchmarks/results/point_cloud_pair_repair_train.jsonl

Resumes: (pair, variant) records already in ``--out`` are skipped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from point_clouds import Shapes, correspondence_lines, landmarks_for  # noqa: E402

SHORTCUT = 3.0  # a neighbour pair is a true shortcut when its mesh geodesic exceeds this x its length


def true_shortcuts(i: int, P: np.ndarray, evaluator, k: int = 30) -> np.ndarray:
    """The true shortcuts among the ``k``-nearest pairs of shape ``i``'s vertex cloud, ``(m, 2)``, ``a < b``."""
    from corrkit.pointcloud import knn

    dist, idx = knn(P, k)
    D = evaluator.distances(i)
    bad = D[np.arange(len(P))[:, None], idx] > SHORTCUT * dist
    rows = np.repeat(np.arange(len(P)), k)[bad.ravel()]
    cols = idx.ravel()[bad.ravel()]
    return np.unique(np.stack([np.minimum(rows, cols), np.maximum(rows, cols)], 1), axis=0)


def overlap(cut: np.ndarray, truth: np.ndarray) -> tuple[int, int]:
    """``(cut pairs that are true shortcuts, true shortcuts)``."""
    if not len(cut) or not len(truth):
        return 0, len(truth)
    n = int(max(cut.max(), truth.max())) + 1
    return int(np.isin(cut[:, 0] * n + cut[:, 1], truth[:, 0] * n + truth[:, 1]).sum()), len(truth)


def error_of(result, i: int, j: int, orig_M, orig_N, evaluator) -> float:
    """Mean geodesic error on the source mesh, in sqrt(area) (as benchmarks/point_clouds.py)."""
    truth = correspondence_lines(i, j)[orig_N]
    ok = truth >= 0
    D = evaluator.distances(i)
    return float((D[truth[ok], orig_M[result.p2p[ok]]] / np.sqrt(ic.load_shape(i).area)).mean())


def match(S, T, lm, k: int):
    """The product's vertex-cloud match (IFM, partial off), eigenbases without the disk cache."""
    from corrkit.pipeline import run_match
    from corrkit.threads import blas_threads

    t = time.perf_counter()
    for shape in (S, T):
        shape.laplacian  # noqa: B018
        with blas_threads(1):
            shape.eigenbasis(k, use_cache=False)
    prep = time.perf_counter() - t
    t = time.perf_counter()
    result = run_match(S, T, lm, "fmap", {"partial": "off"}, "ifm", {"partial": "off"}, threads=1)
    return result, prep, time.perf_counter() - t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", default="train:20")
    ap.add_argument("--only", default=None, help="comma-separated i-j pairs to run (of --pairs or any)")
    ap.add_argument("--stretch", default="8")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--region", default="", help="comma-separated stretch thresholds of region_pairs variants")
    ap.add_argument("--region-one", default="",
                    help="as --region, but only the shape with more cut pairs is repaired")
    ap.add_argument("--oracle-target", action="store_true",
                    help="also cut the true shortcuts of the target only (the source left as it is)")
    ap.add_argument("--oracle-fractions", default="",
                    help="comma-separated shares: also cut a random share of the true shortcuts (seed 0)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from cloud_repair_study import RepairedCloud, repair_pair

    from corrkit.pipeline import eigenpairs_needed
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    if args.only:
        pairs = [tuple(int(x) for x in p.split("-")) for p in args.only.split(",")]
    elif args.pairs == "test":
        pairs = ic.test_pairs_80_89()
    else:
        pairs = ic.train_pairs(int(args.pairs.split(":")[1]))
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["variant"], r["source"], r["target"]))
    shapes, evaluator = Shapes(k), ic.Evaluator()
    variants = [f"stretch{float(s):g}" for s in args.stretch.split(",") if s] + (["oracle"] if args.oracle else [])
    variants += [f"oracle{float(f):g}" for f in args.oracle_fractions.split(",") if f]
    variants += ["oracle_target"] if args.oracle_target else []
    variants += [f"region{float(c):g}" for c in args.region.split(",") if c]
    variants += [f"region_one{float(c):g}" for c in args.region_one.split(",") if c]
    for i, j in pairs:
        todo = [v for v in ["product"] + variants if (v, i, j) not in done]
        if not todo:
            continue
        S, orig_M, _, _ = shapes.get("vertices", i)
        T, orig_N, _, _ = shapes.get("vertices", j)
        lm = landmarks_for(i, j, orig_M, orig_N, S, T)
        first, _, t_first = match(S, T, lm, k)
        recs = [{"variant": "product", "source": i, "target": j,
                 "mean": error_of(first, i, j, orig_M, orig_N, evaluator), "match_s": t_first}]
        truth = None
        if args.oracle or len(variants):
            truth = (true_shortcuts(i, S.vertices, evaluator), true_shortcuts(j, T.vertices, evaluator))
        for v in variants:
            if (v, i, j) in done:
                continue
            t = time.perf_counter()
            if v == "oracle_target":
                S2, T2 = RepairedCloud(S, np.zeros((0, 2), dtype=np.int64)), RepairedCloud(T, truth[1])
                rounds = 1
            elif v.startswith("oracle"):
                share = float(v[len("oracle"):] or 1.0)
                rng = np.random.default_rng(0)
                S2, T2 = (RepairedCloud(X, t[rng.random(len(t)) < share]) for X, t in ((S, truth[0]), (T, truth[1])))
                rounds = 1
            elif v.startswith("region_one"):
                S2, T2 = repair_pair(S, T, first.p2p, first.final.C, float(v[len("region_one"):]), region=True)
                none = np.zeros((0, 2), dtype=np.int64)
                S2, T2 = (S2, RepairedCloud(T, none)) if len(S2.cut) > len(T2.cut) else (RepairedCloud(S, none), T2)
                rounds = 1
            elif v.startswith("region"):
                S2, T2 = repair_pair(S, T, first.p2p, first.final.C, float(v[len("region"):]), region=True)
                rounds = 1
            else:
                S2, T2 = repair_pair(S, T, first.p2p, first.final.C, float(v[len("stretch"):]))
                rounds = args.rounds
            t_cut = time.perf_counter() - t
            rec = {"variant": v, "source": i, "target": j, "rounds": rounds}
            for r in range(rounds):
                res, prep, t_match = match(S2, T2, lm, k)
                rec.update({f"mean_r{r + 1}": error_of(res, i, j, orig_M, orig_N, evaluator),
                            f"cut_r{r + 1}": [len(S2.cut), len(T2.cut)],
                            f"true_cut_r{r + 1}": [overlap(S2.cut, truth[0])[0], overlap(T2.cut, truth[1])[0]],
                            f"prep_s_r{r + 1}": prep, f"match_s_r{r + 1}": t_match})
                if r + 1 < rounds:
                    t = time.perf_counter()
                    S2, T2 = repair_pair(S, T, res.p2p, res.final.C, float(v[len("stretch"):]))
                    t_cut += time.perf_counter() - t
            rec.update({"mean": rec[f"mean_r{rounds}"], "true_shortcuts": [len(truth[0]), len(truth[1])],
                        "cut_s": t_cut})
            recs.append(rec)
        with out.open("a") as fh:
            for rec in recs:
                if (rec["variant"], i, j) not in done:
                    fh.write(json.dumps(rec) + "\n")
        print(" ".join(f"{r['variant']} {1000 * r['mean']:.1f}" + (f" cut {r['cut_r1']} true {r['true_cut_r1']}/"
                                                                  f"{r['true_shortcuts']}" if "cut_r1" in r else "")
                       for r in recs), f"({i}->{j})", flush=True)


if __name__ == "__main__":
    main()
