"""Pointwise variants near the cut of a partial target, from the product's saved maps (round 14, training).

``plane14_diagnose.py`` keeps, per training cut, the product's start and result and each cut
vertex's distance to the cut's boundary. Its records show the result's error rising towards the cut
(the part's spectral functions see a boundary the full shape does not have) while the start's,
from landmark geodesics, is flat. Each variant here changes the result's matches of the vertices
within a band of the boundary only, and one JSON line per (cut, variant) records the error on the
kept part:

- ``product``: the saved result, unchanged;
- ``start<b>``: the start's matches in the band ``b`` (sqrt(area)), the result's elsewhere;
- ``band<b>``: each band vertex re-matched by its geodesic distances to the nearest trusted
  anchors (:func:`band_rematch`; anchors: farthest-point samples of the result beyond the band, and
  the landmarks), over the full-shape vertices within a window of its current match;
- ``band<b>w<w>k<k>a<a>i<i>``: the same with window ``w``, ``k`` nearest anchors, ``a`` anchors, anchors
  beyond ``i`` only; ``c``: anchors only where the start and the result agree; a final ``g``: the
  anchors matched by the ground truth (an oracle);
- ``rematch``: the product's own :func:`corrkit.partial_band.boundary_rematch` on the saved result
  (the saved maps are the product without it, ``partial_boundary`` off), so ``rematch`` is the
  product of round 14 on; ``rematch_summed``: the same with round 14's boundary distance, whose edge
  graph summed an edge listed twice in one direction (:func:`summed_boundary_distance`; fixed in
  round 15, kept to measure the fix). Their records also carry ``dist_change``, the largest change of
  a part vertex's boundary distance between the two graphs (sqrt(area) of the full shape), and
  ``dist_changed``, how many vertices' distances changed.

    python benchmarks/plane14_variants.py --maps /tmp/plane14 --variants product,start0.1,band0.1,band0.2 \
        --out benchmarks/results/plane14/variants_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair  # noqa: E402

ANCHORS = 48  # farthest-point anchors beyond the band
NEAREST = 8  # anchors per band vertex
WINDOW = 0.1  # sqrt(area) of the full shape, Euclidean, around the current match


def band_rematch(part, full, land: np.ndarray, dist: np.ndarray, band: float, ratio: float, lm_part: np.ndarray,
                 lm_full: np.ndarray, anchors: int = ANCHORS, nearest: int = NEAREST,
                 window: float = WINDOW, truth: np.ndarray | None = None, inner: float | None = None,
                 agree: np.ndarray | None = None) -> np.ndarray:
    """``land`` with the part vertices closer than ``band`` to the cut re-matched by local geodesic coordinates.

    ``dist`` is each part vertex's distance to the boundary (part units), ``ratio`` the area ratio;
    ``band`` and ``window`` are in units of the full shape's sqrt(area) (the part's distances are
    brought to the full shape's scale by the median ratio of the anchors' pairwise distances). For a band vertex ``x``
    with nearest anchors ``a_k`` (geodesic on the part), the new match minimises over the full-shape
    vertices ``y`` within ``window`` of ``land[x]``: ``sum_k ((d_F(f(a_k), y) - s d_P(a_k, x)) /
    (s d_P(a_k, x) + h))^2`` (``h`` the full shape's mean edge length): relative residuals, so the
    nearest anchors, whose distances the cut changes least, count most. ``inner``: anchors only
    beyond this distance from the cut (default ``band``); ``agree``: only among the part vertices
    where this second map (the start) lands within 0.02 sqrt(area(full)) of ``land``. ``truth`` (an oracle):
    the anchors' matches from the ground truth instead of ``land``.
    """
    from corrkit.geodesics import geodesic_solver
    from corrkit.geometry import farthest_point_sampling

    unit_F = float(np.sqrt(full.area))
    # the part's own length scale: sqrt(part area / ratio) is the full body's in the part's units
    unit_P = float(np.sqrt(part.area / min(max(ratio, 0.25), 1.0)))
    far = dist >= (band if inner is None else inner) * unit_P
    if agree is not None:
        far &= np.linalg.norm(full.vertices[agree] - full.vertices[land], axis=1) < 0.02 * unit_F
    inside = np.flatnonzero(far)
    todo = np.flatnonzero(dist < band * unit_P)
    if len(inside) < nearest or not len(todo):
        return land.copy()
    picked = inside[farthest_point_sampling(part.vertices[inside], min(anchors, len(inside)), 0)]
    a_P = np.concatenate([np.asarray(lm_part, np.int64), picked])
    a_F = np.concatenate([np.asarray(lm_full, np.int64), (land if truth is None else truth)[picked]])
    D_P = geodesic_solver(part, for_matching=True).distances(a_P)  # (A, n_P)
    D_F = geodesic_solver(full, for_matching=True).distances(a_F)  # (A, n_F)
    pair_P, pair_F = D_P[:, a_P], D_F[:, a_F]
    ok = pair_P > 0.1 * unit_P
    s = float(np.median(pair_F[ok] / pair_P[ok])) if ok.any() else 1.0
    h = float(full.mean_edge_length)
    out = land.copy()
    V_F = full.vertices
    for start in range(0, len(todo), 64):
        xs = todo[start:start + 64]
        dP = s * D_P[:, xs]  # (A, c)
        near = np.argsort(dP, axis=0)[:nearest]  # (k, c)
        for c, x in enumerate(xs):
            cand = np.flatnonzero(np.linalg.norm(V_F - V_F[land[x]], axis=1) < window * unit_F)
            k = near[:, c]
            target = dP[k, c][:, None]
            cost = (((D_F[k][:, cand] - target) / (target + h)) ** 2).sum(axis=0)
            out[x] = cand[int(np.argmin(cost))]
    return out


def summed_boundary_distance(shape) -> np.ndarray:
    """Round 14's :func:`corrkit.partial_band.boundary_distance`: the three edges of every triangle as
    sparse entries, so an edge listed twice in one direction (two neighbours of opposite orientation,
    a non-manifold edge) weighed the sum of its lengths."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    from corrkit.geometry import boundary_vertices

    F = np.asarray(shape.faces)
    n = shape.n_vertices
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(shape.vertices[e[:, 0]] - shape.vertices[e[:, 1]], axis=1)
    G = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(G.maximum(G.T), directed=False, indices=boundary_vertices(F, n), min_only=True)


def product_rematch(T, M, land: np.ndarray, ratio: float, lm: np.ndarray, summed: bool) -> np.ndarray:
    """The product's boundary re-match of ``land``; ``summed``: with round 14's boundary distance."""
    from unittest import mock

    import corrkit.partial_band as pb

    distance = summed_boundary_distance if summed else pb.boundary_distance
    with mock.patch.object(pb, "boundary_distance", distance):
        return pb.boundary_rematch(T, M, land, ratio, lm[:, 1], lm[:, 0])[0]


def outside(D: np.ndarray, gt: np.ndarray, land: np.ndarray, mass: np.ndarray, scale: float) -> dict:
    """How much of the part lands off the true image of the part (the region the cut removed, by the
    ground truth): the part's mass whose match is over 0.02 sqrt(area) from the true image, its share
    of the error, and the mean such distance."""
    ok = gt >= 0
    image = np.unique(gt[ok])
    off = D[image][:, land[ok]].min(axis=0) * scale
    err = D[gt[ok], land[ok]] * scale
    m = np.asarray(mass)[ok]
    far = off > 0.02
    return {"outside_mass": float(m[far].sum() / m.sum()),
            "outside_share": float((m[far] * err[far]).sum() / max(float((m * err).sum()), 1e-300)),
            "outside_mean": float((m * off).sum() / m.sum())}


def parse(name: str) -> tuple[str, dict]:
    if name in ("product", "rematch", "rematch_summed"):
        return name, {}
    m = re.fullmatch(r"start([\d.]+)", name)
    if m:
        return "start", {"band": float(m[1])}
    m = re.fullmatch(r"band([\d.]+)(?:w([\d.]+))?(?:k(\d+))?(?:a(\d+))?(?:i([\d.]+))?(c?)(g?)", name)
    if m:
        kw = {"band": float(m[1])}
        if m[2]:
            kw["window"] = float(m[2])
        if m[3]:
            kw["nearest"] = int(m[3])
        if m[4]:
            kw["anchors"] = int(m[4])
        if m[5]:
            kw["inner"] = float(m[5])
        if m[6]:
            kw["consensus"] = True
        if m[7]:
            kw["oracle"] = True
        return "band", kw
    raise SystemExit(f"unknown variant {name!r}")


def main(argv=None) -> None:
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", default="/tmp/plane14")
    ap.add_argument("--variants", default="product,start0.1,band0.1,band0.2")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--cuts", type=int, default=0, help="the first N training pairs that have saved maps (0: all)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    import partial_shapes

    partial_shapes.CUT = args.cut
    set_thread_budget(1)
    evaluator = ic.Evaluator()
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"], r["variant"]))
    paths = sorted(Path(args.maps).glob("maps_*.npz"))
    if args.cuts:
        order = {f"maps_{i:03d}_{j:03d}.npz": k for k, (i, j) in enumerate(ic.train_pairs(200))}
        paths = sorted((p for p in paths if p.name in order), key=lambda p: order[p.name])[:args.cuts]
    for path in paths:
        i, j = (int(x) for x in path.stem.split("_")[1:])
        names = [n for n in args.variants.split(",") if (i, j, n) not in done]
        if not names:
            continue
        z = np.load(path)
        M, T, kept, inv, lm, gt, fraction = cut_target_pair(i, j)
        D = evaluator.distances(i)
        ok = gt >= 0
        scale = 1 / np.sqrt(M.area)
        for name in names:
            kind, kw = parse(name)
            t = time.perf_counter()
            land = z["final"].copy()
            if kind == "start":
                band = z["dist"] < kw["band"] * np.sqrt(M.area)
                land[band] = z["start"][band]
            elif kind == "band":
                truth = np.where(gt >= 0, gt, land) if kw.pop("oracle", False) else None
                if kw.pop("consensus", False):
                    kw["agree"] = z["start"]
                land = band_rematch(T, M, land, z["dist"], ratio=float(z["ratio"]), lm_part=lm[:, 1],
                                    lm_full=lm[:, 0], truth=truth, **kw)
            elif kind.startswith("rematch"):
                land = product_rematch(T, M, land, float(z["ratio"]), lm, summed=kind == "rematch_summed")
            seconds = time.perf_counter() - t
            err = D[gt[ok], land[ok]] * scale
            band_mask = (z["dist"] < 0.1 * np.sqrt(M.area))[ok]
            rec = {"source": i, "target": j, "variant": name, "landmarks": int(len(lm)), "fraction": fraction,
                   "mean": float(err.mean()), "band0.1": float(err[band_mask].mean()) if band_mask.any() else None,
                   "seconds": seconds, "ratio": float(z["ratio"]),
                   "true_ratio": float(M.mass[np.unique(gt[ok])].sum() / M.mass.sum()),
                   **outside(D, gt, land, T.mass, scale)}
            if kind.startswith("rematch"):
                from corrkit.partial_band import boundary_distance

                change = np.abs(boundary_distance(T) - summed_boundary_distance(T))
                rec.update(dist_change=float(change.max() * scale), dist_changed=int((change > 1e-12).sum()))
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{i:03d}->{j:03d} lm {len(lm)} {name:16s} {1000 * rec['mean']:6.1f} "
                  f"band {1000 * (rec['band0.1'] or 0):6.1f} "
                  f"{seconds:.1f} s", flush=True)


if __name__ == "__main__":
    main()
