"""Where the product loses on partial targets cut by a plane (round 14, training cuts only).

For each training pair (source i, target j cut by ``partial_shapes.cut``), the product of round 13
(``fmap partial=auto``, ``ifm partial=auto partial_boundary=false``; ``--boundary``: round 14's) is run
once and one JSON line records:

- the landmarks left on the cut, the kept fraction, the area ratio IFM used and the one read off the
  start (``measured``, the ratio without :data:`corrkit.partial_init.RATIO_MARGIN`);
- the error on the kept part of the start (``start``) and of the result (``mean``), the start's name
  and the keep-start check;
- the result's per-vertex error against the graph-geodesic distance of the cut vertex to the cut's
  boundary, in bands (units of sqrt(area) of the source): the part's mass, mean error and share of the
  total error in each band (``bands``);
- whole misplaced regions: the part's mass with an error over ``BAD`` and its share of the total
  error, and the largest connected region of such vertices (``bad``; its mass and whether it touches
  the boundary band).

The maps (start, result) and the boundary distances go to ``--maps DIR`` (outside the repository)
so that pointwise variants can be measured from the same states (``plane14_variants.py``).

    python benchmarks/plane14_diagnose.py --pairs 30 --maps /tmp/plane14 \
        --out benchmarks/results/plane14/diagnose_train.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error, run_training_cuts  # noqa: E402

#: Band edges of the distance to the cut's boundary (sqrt(area) of the source).
BANDS = (0.0, 0.05, 0.1, 0.2, 0.3, np.inf)
#: A vertex with an error over this (sqrt(area)) is misplaced (a body's half width is about 0.1-0.15).
BAD = 0.1


def regions(T, bad: np.ndarray) -> tuple[np.ndarray, int]:
    """``(label per vertex (-1: not bad), number of regions)``: connected regions of ``bad`` vertices."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    F = T.faces
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = e[bad[e[:, 0]] & bad[e[:, 1]]]
    G = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(T.n_vertices,) * 2)
    _, labels = connected_components(G, directed=False)
    labels = np.where(bad, labels, -1)
    return labels, int(len(np.unique(labels[bad]))) if bad.any() else 0


def describe_errors(T, err: np.ndarray, dist: np.ndarray, scale: float) -> dict:
    """The band and region figures of one map's per-vertex error ``err`` (module docstring)."""
    mass = np.asarray(T.mass, dtype=np.float64)
    total = float((mass * err).sum())
    d = dist * scale
    bands = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True):
        m = (d >= lo) & (d < hi)
        w = float(mass[m].sum())
        bands.append({"lo": lo, "hi": None if np.isinf(hi) else hi, "mass": w / mass.sum(),
                      "mean": float((mass[m] * err[m]).sum() / max(w, 1e-300)),
                      "share": float((mass[m] * err[m]).sum() / max(total, 1e-300))})
    bad = err > BAD
    labels, count = regions(T, bad)
    share = float((mass[bad] * err[bad]).sum() / max(total, 1e-300))
    out = {"mass": float(mass[bad].sum() / mass.sum()), "share": share,
           "regions": count, "largest": 0.0, "largest_share": 0.0, "largest_min_dist": None}
    if count:
        sizes = np.bincount(labels[bad], weights=mass[bad])
        big = int(np.argmax(sizes))
        m = labels == big
        out.update(largest=float(sizes[big] / mass.sum()),
                   largest_share=float((mass[m] * err[m]).sum() / max(total, 1e-300)),
                   largest_min_dist=float(d[m].min()), largest_mean_dist=float(d[m].mean()))
    return {"bands": bands, "bad": out}


def run_pair(i: int, j: int, evaluator, maps: Path, boundary: bool = False) -> list[dict]:
    from corrkit.partial_band import boundary_distance
    from corrkit.pipeline import run_match

    M, T, kept, inv, lm, gt, fraction = cut_target_pair(i, j)
    error = kept_error(evaluator, i, M, gt)
    t = time.perf_counter()
    ifm = {"partial": "auto", "partial_boundary": boundary}
    result = run_match(M, T, lm, "fmap", {"partial": "auto"}, "ifm", ifm, threads=1)
    seconds = time.perf_counter() - t
    start = np.asarray(result.init.p2p, dtype=np.int64)
    final = np.asarray(result.p2p, dtype=np.int64)
    dist = boundary_distance(T)  # the product's (round 15: one edge graph, corrkit.map_scores.edge_graph)
    scale = 1 / np.sqrt(M.area)
    ok = gt >= 0
    D = evaluator.distances(i)
    err = np.zeros(T.n_vertices)
    err[ok] = D[gt[ok], final[ok]] * scale
    err_start = np.zeros(T.n_vertices)
    err_start[ok] = D[gt[ok], start[ok]] * scale
    part = result.init.info.get("partial") or {}
    info = result.final.info
    rec = {"source": i, "target": j, "landmarks": int(len(lm)), "fraction": fraction, "seconds": seconds,
           "partial": info.get("partial"), "ratio": info.get("partial_ratio"),
           "measured": None if part.get("ratio") is None else float(part["ratio"]) / 1.08,
           "start_name": result.init.info.get("start"), "start_check": info.get("start_check"),
           "start": error(start), "mean": error(final), "n_target": int(T.n_vertices),
           "final": describe_errors(T, err, dist, scale), "start_split": describe_errors(T, err_start, dist, scale)}
    maps.mkdir(parents=True, exist_ok=True)
    np.savez(maps / f"maps_{i:03d}_{j:03d}.npz", start=start, final=final, dist=dist,
             ratio=np.float64(info.get("partial_ratio") or np.nan))
    return [rec]


def describe(recs: list[dict]) -> str:
    r = recs[0]
    b = r["final"]["bands"]
    return (f"start {1000 * r['start']:6.1f} final {1000 * r['mean']:6.1f} ratio {r['ratio'] or 0:.3f} "
            f"(kept {r['fraction']:.3f}) band<0.05 share {b[0]['share']:.2f} bad {r['final']['bad']['share']:.2f} "
            f"{r['seconds']:.0f} s")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=30, help="the first N of ifm_common.train_pairs")
    ap.add_argument("--skip", type=int, default=0)
    ap.add_argument("--only-landmarks", type=int, default=0)
    ap.add_argument("--maps", default="/tmp/plane14")
    ap.add_argument("--boundary", action="store_true",
                    help="with the boundary re-match (partial_boundary; off: the product before round 14)")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    import partial_shapes

    partial_shapes.CUT = args.cut
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    evaluator = ic.Evaluator()
    run_training_cuts(args, lambda i, j: run_pair(i, j, evaluator, Path(args.maps), args.boundary), describe)


if __name__ == "__main__":
    main()
