"""Area-ratio estimates of a partial target against the truth (round 14, training plane cuts).

From the product's saved start and result (``plane14_diagnose.py --maps``), per cut:

- ``truth``: the source's area whose FAUST_r template points (the ``.vts`` lines) lie on the kept part
  of target j, over the source's area (:func:`true_ratio`); ``true``: the ``cover`` of the
  ground-truth map (biased high by the reach);
- ``read``: :func:`corrkit.partial.map_area_ratio` of a map (the product reads it off the start and
  raises it by :data:`corrkit.partial_init.RATIO_MARGIN`);
- ``local``: the same length scale from sample pairs at most 0.4 of the largest distance apart and
  samples away from the cut (a cut lengthens long geodesics on the part);
- ``cover``: the source area within two mean edge lengths (Euclidean) of the map's image, over the
  source area: no length scale at all;

each from the start, the result and the ground truth.

    python benchmarks/plane14_ratio.py --maps /tmp/plane14 --out benchmarks/results/plane14/ratio_train.jsonl
    python benchmarks/plane14_ratio.py --report benchmarks/results/plane14/ratio_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from partial_shapes import cut_target_pair  # noqa: E402


def true_ratio(i: int, j: int) -> float:
    """The area ratio of source i against the plane cut of target j from the template correspondence:
    each ``.vts`` line's source vertex, weighted by its area over the lines sharing it, counts when the
    line's target vertex is kept."""
    import ifm_common as ic
    from partial_shapes import cut

    M = ic.load_shape(i)
    _, kept, _ = cut(j)
    src, tgt = ic.gt_rows(i), ic.gt_rows(j)
    keep = np.zeros(ic.load_shape(j).n_vertices, dtype=bool)
    keep[kept] = True
    w = np.asarray(M.mass)[src] / np.bincount(src, minlength=M.n_vertices)[src]
    return float((w * keep[tgt]).sum() / w.sum())


def report(path: str) -> str:
    """Each estimate's mean signed and absolute difference from ``truth`` (raised by the margin, too)."""
    recs = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    out = [f"{len(recs)} cuts", "", "| estimate | mean - truth | mean abs | x 1.08: mean - truth | mean abs |",
           "|---|---|---|---|---|"]
    for k in ["used", "fraction"] + [f"{a}_{b}" for a in ("read", "local", "cover") for b in ("start", "final", "gt")]:
        d = np.array([r[k] - r["truth"] for r in recs])
        m = np.array([r[k] * 1.08 - r["truth"] for r in recs])
        out.append(f"| {k} | {d.mean():+.3f} | {np.abs(d).mean():.3f} | {m.mean():+.3f} | {np.abs(m).mean():.3f} |")
    return "\n".join(out)


def cover_ratio(full, land: np.ndarray, reach: float = 2.0) -> float:
    """Area of ``full`` within ``reach`` mean edge lengths of the image ``land``, over its area."""
    from scipy.spatial import cKDTree

    tree = cKDTree(full.vertices[np.unique(land)])
    d, _ = tree.query(full.vertices)
    mass = np.asarray(full.mass)
    return float(mass[d <= reach * full.mean_edge_length].sum() / mass.sum())


def local_ratio(part, full, land: np.ndarray, dist: np.ndarray, samples: int = 24, near: float = 0.4,
                away: float = 0.05) -> float:
    """:func:`corrkit.partial.map_area_ratio` from samples farther than ``away`` sqrt(area(part)) from
    the cut and pairs at most ``near`` of the largest distance apart."""
    from corrkit.geodesics import geodesic_solver
    from corrkit.geometry import farthest_point_sampling
    from corrkit.partial import pairwise_distances

    pool = np.flatnonzero(dist > away * np.sqrt(part.area))
    a = pool[farthest_point_sampling(part.vertices[pool], min(samples, len(pool)), 0)]
    b = land[a]
    d_p = pairwise_distances(geodesic_solver(part, for_matching=True).distances(a)[:, a])
    d_f = pairwise_distances(geodesic_solver(full, for_matching=True).distances(b)[:, b])
    keep = (d_p > 0.1 * d_p.max()) & (d_p < near * d_p.max())
    s = float(np.median(d_f[keep] / d_p[keep]))
    return float(min(max(s**2 * part.area / full.area, 0.02), 1.0))


def main(argv=None) -> None:
    from corrkit.partial import map_area_ratio
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", default="/tmp/plane14")
    ap.add_argument("--out")
    ap.add_argument("--report")
    args = ap.parse_args(argv)
    if args.report:
        print(report(args.report))
        return
    set_thread_budget(1)
    out = Path(args.out)
    done = set()
    if out.is_file():
        done = {(r["source"], r["target"]) for r in map(json.loads, out.read_text().splitlines())}
    for path in sorted(Path(args.maps).glob("maps_*.npz")):
        i, j = (int(x) for x in path.stem.split("_")[1:])
        if (i, j) in done:
            continue
        z = np.load(path)
        M, T, kept, inv, lm, gt, fraction = cut_target_pair(i, j)
        truth = gt.copy()
        truth[truth < 0] = z["final"][truth < 0]  # the few cut vertices without a ground-truth line
        rec = {"source": i, "target": j, "landmarks": int(len(lm)), "fraction": fraction,
               "used": float(z["ratio"]), "true": cover_ratio(M, truth), "truth": true_ratio(i, j)}
        for name, land in (("start", z["start"]), ("final", z["final"]), ("gt", truth)):
            rec[f"read_{name}"] = map_area_ratio(T, M, np.arange(T.n_vertices), land)
            rec[f"local_{name}"] = local_ratio(T, M, land, z["dist"])
            rec[f"cover_{name}"] = cover_ratio(M, land)
        with out.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{i:03d}->{j:03d} true {rec['true']:.3f} used {rec['used']:.3f} " + " ".join(
            f"{k} {rec[k]:.3f}" for k in rec if k.split('_')[0] in ("read", "local", "cover")), flush=True)


if __name__ == "__main__":
    main()
