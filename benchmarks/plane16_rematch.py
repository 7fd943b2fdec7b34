"""A partial-aware final step tried in round 16: every part vertex re-matched by geodesics to nearby anchors.

Round 15 saw IFM make good 2-landmark starts of plane-cut targets worse (25 -> 42, 28 -> 62); round
16 found that IFM's result on those cuts lands at 20-60 whatever the start (starts under 25: worse by
3.7 on average; starts of 50-80: better by 18). The start is intrinsic (nearest neighbours in landmark
geodesic coordinates), IFM's map is spectral, and the part's spectrum is wrong near its cut. This
variant keeps IFM's map at ``ANCHORS`` farthest-point samples of the part and re-matches *every*
part vertex as :func:`corrkit.partial_band.boundary_rematch` re-matches the band along the cut: the
full-shape vertex within ``WINDOW`` of its current match whose geodesic distances to the matches of
its nearest anchors agree best with its own (relative residuals). It is the band step with the band
widened to the whole part.

For each record of a ``plane16_scores.py`` output (and the maps the run saved) it writes the
ground-truth error of the start, of IFM's result, and of both re-matched.

    python benchmarks/plane16_rematch.py benchmarks/results/plane16/fit_seeds0to3_scores.jsonl \
        --maps /tmp/plane15 --tag _partial_hypotheses-branched --out benchmarks/results/plane16/rematch_fit.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import plane15_flips as pf  # noqa: E402
from partial_shapes import kept_error  # noqa: E402

ANCHORS = 96
NEAREST = 8
WINDOW = 0.1


def whole_rematch(part, full, land: np.ndarray, lm_part: np.ndarray, lm_full: np.ndarray,
                  anchors: int = ANCHORS, nearest: int = NEAREST, window: float = WINDOW) -> np.ndarray:
    """``land`` with every part vertex (landmarks kept) re-matched by its nearest anchors (module docstring)."""
    from corrkit.evaluation import geodesic_solver
    from corrkit.geometry import farthest_point_sampling

    land = np.asarray(land, dtype=np.int64)
    picked = farthest_point_sampling(part.vertices, min(int(anchors), part.n_vertices), 0)
    a_P = np.concatenate([lm_part, picked])
    a_F = np.concatenate([lm_full, land[picked]])
    D_P = geodesic_solver(part, for_matching=True).distances(a_P)
    D_F = geodesic_solver(full, for_matching=True).distances(a_F)
    pair_P, pair_F = D_P[:, a_P], D_F[:, a_F]
    unit_F = float(np.sqrt(full.area))
    ok = (pair_P > 0.1 * np.sqrt(part.area)) & np.isfinite(pair_P) & np.isfinite(pair_F)
    s = float(np.median(pair_F[ok] / pair_P[ok])) if ok.any() else 1.0
    h = float(full.mean_edge_length)
    out = land.copy()
    V_F = full.vertices
    todo = np.setdiff1d(np.arange(part.n_vertices), lm_part)
    k = min(int(nearest), len(a_P))
    for x in todo:
        dP = s * D_P[:, x]
        rows = np.argsort(dP)[:k + 1]
        rows = rows[np.isfinite(dP[rows]) & (dP[rows] > 0)][:k]  # an anchor on x itself says nothing
        if not len(rows):
            continue
        cand = np.flatnonzero(np.linalg.norm(V_F - V_F[land[x]], axis=1) < window * unit_F)
        want = dP[rows][:, None]
        with np.errstate(invalid="ignore"):
            cost = (((D_F[rows][:, cand] - want) / (want + h)) ** 2).sum(axis=0)
        if np.isfinite(cost).any():
            out[x] = cand[int(np.nanargmin(np.where(np.isfinite(cost), cost, np.nan)))]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scores", help="a plane16_scores.py output (the records to run)")
    ap.add_argument("--maps", required=True)
    ap.add_argument("--tag", default="")
    ap.add_argument("--only", default=None, help="source,target pairs to run (e.g. 7-27,44-36)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    only = None if not args.only else {tuple(map(int, p.split("-"))) for p in args.only.split(",")}
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"], r["seed"]))
    evaluator = ic.Evaluator()
    for line in Path(args.scores).read_text().splitlines():
        r = json.loads(line)
        i, t, seed = r["source"], r["target"], r["seed"]
        if (i, t, seed) in done or (only and (i, t) not in only):
            continue
        pf.CUT = r.get("cut") or "plane"
        M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
        names = (f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{args.tag}.npz", f"maps_{i:03d}_{t:03d}_{seed}{args.tag}.npz")
        saved = np.load(next(Path(args.maps) / n for n in names if (Path(args.maps) / n).is_file()))
        error = kept_error(evaluator, i, M, gt)
        row = {k: r[k] for k in ("source", "target", "seed", "landmarks", "kept_in_run")}
        for name in ("start", "final"):
            p2p = saved[name].astype(np.int64)
            row[name] = error(p2p)
            row[f"{name}_rematched"] = error(whole_rematch(T, M, p2p, lm[:, 1], lm[:, 0]))
        with out.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(f"{i:03d}->{t:03d} start {1000 * row['start']:6.1f} -> {1000 * row['start_rematched']:6.1f}  "
              f"ifm {1000 * row['final']:6.1f} -> {1000 * row['final_rematched']:6.1f}", flush=True)


if __name__ == "__main__":
    main()
