"""A slide correction for a partial target's map next to the cut, replayed on saved raw maps (round 17).

Diagnosis (``plane17_slide.py``): IFM's result on a plane cut slides each cut's near-cut matches
coherently along the source's normal to the cut's image, most often outwards (into the cut-away
region). The slide is measured here without a ground truth through distances to the part's *far
region* ``F`` (part vertices beyond ``far`` √area of the cut, where the map is good):

- ``psi_N(j)``: the part's edge-graph distance of vertex ``j`` to ``F`` (in the full body's √area,
  the part's area over the ratio, as the band step scales it);
- ``psi_M(y)``: the source's edge-graph distance of vertex ``y`` to ``F``'s image under the map;
- the residual ``r(j) = psi_M(p(j)) - psi_N(j)`` is 0 on ``F`` and, for an isometry and a correct
  map, 0 everywhere; a map whose near-cut matches slide outwards has ``r > 0`` there.

:func:`slide_correct` smooths ``r`` over the part (``smooth`` Jacobi steps of the edge graph's
mean) and moves each near-cut match by ``- gain r`` along the source's gradient of ``psi_M``,
snapping to the nearest source vertex; landmarks stay. It acts on IFM's raw result, before the
keep-start test and the band step, so the replayed answer is ``boundary(keep(start, slide(ifm)))``
against the product's ``boundary(keep(start, ifm))`` (``plane16_report.py``'s replay).

    python benchmarks/plane17_lever.py benchmarks/results/plane16/fresh_seed8_raw.jsonl --maps /tmp/plane16/A \
        --tag _partial_keep_start-False_partial_boundary-False --out benchmarks/results/plane17/lever_seed8.jsonl
    python benchmarks/plane17_lever.py --report benchmarks/results/plane17/lever_seed8.jsonl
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

GAP = 0.03  # corrkit.partial_refine.KEEP_START_GAP
#: Variants replayed on every record: (far, smooth, gain).
VARIANTS = ((0.3, 20, 1.0), (0.3, 20, 0.5), (0.3, 5, 1.0), (0.2, 20, 1.0), (0.4, 20, 1.0))


def graph_distance(shape, sources: np.ndarray) -> np.ndarray:
    """Edge-graph distance (user units) of every vertex to the set ``sources``."""
    from scipy.sparse.csgraph import dijkstra

    from corrkit.map_scores import edge_graph

    return dijkstra(edge_graph(shape), directed=False, indices=np.unique(sources), min_only=True)


def smooth_on(shape, f: np.ndarray, steps: int) -> np.ndarray:
    """``steps`` Jacobi steps of the edge graph's neighbour mean (a vertex and its neighbours, equally)."""
    import scipy.sparse as sp

    from corrkit.geometry import edges

    E = edges(np.asarray(shape.faces, dtype=np.int64))
    n = shape.n_vertices
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])), shape=(n, n)).tocsr()
    A = A + sp.identity(n, format="csr")
    A = sp.diags(1 / np.asarray(A.sum(axis=1)).ravel()) @ A
    for _ in range(int(steps)):
        f = A @ f
    return f


def slide_correct(part, full, land: np.ndarray, ratio: float, lm_part: np.ndarray | None = None,
                  far: float = 0.3, smooth: int = 20, gain: float = 1.0,
                  oracle: np.ndarray | None = None, calibrate: str = "none",
                  shell: float = 0.15) -> tuple[np.ndarray, dict]:
    """``(land corrected, info)``: the slide correction of the module docstring (a mesh part and full shape).

    ``oracle`` (a study only): the part's ground-truth source vertices (-1: none); the residual is then
    the true slide ``psi_M(p(j)) - psi_M(g(j))`` instead of its estimate.

    ``calibrate``: the residual's bias without a slide, measured where the map is good. The same
    residual is computed for the deeper set ``F2`` (beyond ``far + shell``) on the shell between
    ``far`` and ``far + shell``: 'offset' subtracts its median (the image set's noise makes the
    distance to it short), 'affine' its least-squares ``b + a psi`` (an offset and a length scale).
    """
    from plane17_slide import vertex_gradients
    from scipy.spatial import cKDTree

    from corrkit.partial_band import boundary_distance

    land = np.asarray(land, dtype=np.int64)
    unit_F = float(np.sqrt(full.area))
    unit_P = float(np.sqrt(part.area / min(max(float(ratio), 0.25), 1.0)))
    dN = boundary_distance(part) / unit_P
    F = np.flatnonzero(dN >= far)
    if len(F) < 10:
        return land.copy(), {"moved": 0}
    psi_N = graph_distance(part, F) / unit_P
    psi_M = graph_distance(full, land[F]) / unit_F
    r = np.where(np.isfinite(psi_N), psi_M[land] - psi_N, 0.0)
    info: dict = {}
    if calibrate != "none":
        F2 = np.flatnonzero(dN >= far + shell)
        ring = np.flatnonzero((dN >= far) & (dN < far + shell))
        if len(F2) >= 10 and len(ring) >= 10:
            psi_N2 = graph_distance(part, F2) / unit_P
            psi_M2 = graph_distance(full, land[F2]) / unit_F
            r2, x2 = psi_M2[land[ring]] - psi_N2[ring], psi_N2[ring]
            good = np.isfinite(r2) & np.isfinite(x2)
            if calibrate == "affine" and good.sum() >= 10:
                a, b = np.polyfit(x2[good], r2[good], 1)
            else:
                a, b = 0.0, float(np.median(r2[good])) if good.any() else 0.0
            r = np.where(np.isfinite(psi_N), r - b - a * np.where(np.isfinite(psi_N), psi_N, 0.0), 0.0)
            info.update(bias=float(b), slope=float(a))
    if oracle is not None:
        r = np.where(oracle >= 0, psi_M[land] - psi_M[np.maximum(oracle, 0)], 0.0)
    r = np.where(np.isfinite(r), r, 0.0)
    r_s = smooth_on(part, r, smooth)
    grad = vertex_gradients(full, np.where(np.isfinite(psi_M), psi_M, 0.0))
    todo = np.flatnonzero(dN < far)
    if lm_part is not None and len(lm_part):
        todo = np.setdiff1d(todo, lm_part)
    X = full.vertices[land[todo]] - gain * (r_s[todo] * unit_F)[:, None] * grad[land[todo]]
    out = land.copy()
    out[todo] = cKDTree(full.vertices).query(X)[1]
    info.update(moved=int((out != land).sum()), r_band=float(np.mean(r_s[dN < 0.05])) if (dN < 0.05).any() else None)
    return out, info


def replay(rec: dict, maps: Path, evaluator, tag: str) -> dict:
    """Errors of the product's replay and of every variant's, plus the residual's agreement with the truth."""
    from corrkit.partial_band import boundary_distance, boundary_rematch
    from corrkit.partial_select import MapDistortion

    pf.CUT = rec.get("cut", "plane")
    i, t, seed = rec["source"], rec["target"], rec["seed"]
    M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
    names = (f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz", f"maps_{i:03d}_{t:03d}{tag}.npz")
    saved = np.load(next(maps / n for n in names if (maps / n).is_file()))
    start, ifm = saved["start"].astype(np.int64), saved["final"].astype(np.int64)
    ratio = float(rec["ratio"])
    error = kept_error(evaluator, i, M, gt)
    score = MapDistortion(T, M)
    lm_t = lm[:, 1] if len(lm) else None
    lm_s = lm[:, 0] if len(lm) else None

    def answer(p2p):
        keep = score(p2p) - d_start > GAP
        return error(boundary_rematch(T, M, start if keep else p2p, ratio, lm_t, lm_s)[0]), keep

    d_start = score(start)
    out = {k: rec.get(k) for k in ("source", "target", "seed", "cut", "landmarks", "ratio")}
    out["ifm_raw"] = error(ifm)
    out["product"], out["product_kept"] = answer(ifm)
    out["keep_off"] = error(boundary_rematch(T, M, ifm, ratio, lm_t, lm_s)[0])
    # the residual against the truth's (how well psi_M(p) - psi_N estimates psi_M(p) - psi_M(g))
    ok = gt >= 0
    dN = boundary_distance(T) / np.sqrt(T.area / min(max(ratio, 0.25), 1.0))
    F = np.flatnonzero(dN >= 0.3)
    if len(F) >= 10:
        psi_N = graph_distance(T, F) / np.sqrt(T.area / min(max(ratio, 0.25), 1.0))
        psi_M = graph_distance(M, ifm[F]) / np.sqrt(M.area)
        near = ok & (dN < 0.1) & np.isfinite(psi_N)
        est = smooth_on(T, np.where(np.isfinite(psi_N), psi_M[ifm] - psi_N, 0.0), 20)[near]
        true = (psi_M[ifm] - psi_M[np.where(ok, gt, 0)])[near]
        out["residual_vs_slide"] = {"est": float(est.mean()), "true": float(true.mean()),
                                    "corr": float(np.corrcoef(est, true)[0, 1]) if len(est) > 2 else None}
    for far, smooth, gain in VARIANTS:
        name = f"far{far}_s{smooth}_g{gain}"
        corrected, info = slide_correct(T, M, ifm, ratio, lm_t, far, smooth, gain)
        out[name] = {"raw": error(corrected), **dict(zip(("answer", "kept"), answer(corrected), strict=True)),
                     **info}
    return out


#: Screening grid (raw error only): (far, smooth, gain, oracle).
SCREEN = ((0.3, 20, 1.0, False, "none"), (0.3, 20, 1.0, False, "offset"), (0.3, 20, 1.0, False, "affine"),
          (0.3, 20, 0.5, False, "offset"), (0.2, 20, 1.0, False, "offset"), (0.3, 50, 1.0, False, "offset"),
          (0.3, 5, 1.0, True, "none"))


def screen(rec: dict, maps: Path, evaluator, tag: str) -> dict:
    """IFM's raw error with each :data:`SCREEN` correction (no keep-start test, no band step)."""
    pf.CUT = rec.get("cut", "plane")
    i, t, seed = rec["source"], rec["target"], rec["seed"]
    M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
    names = (f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz", f"maps_{i:03d}_{t:03d}{tag}.npz")
    saved = np.load(next(maps / n for n in names if (maps / n).is_file()))
    ifm = saved["final"].astype(np.int64)
    error = kept_error(evaluator, i, M, gt)
    out = {k: rec.get(k) for k in ("source", "target", "seed", "cut", "landmarks", "ratio")}
    out["ifm_raw"] = error(ifm)
    lm_t = lm[:, 1] if len(lm) else None
    for far, smooth, gain, oracle, cal in SCREEN:
        corrected, info = slide_correct(T, M, ifm, float(rec["ratio"]), lm_t, far, smooth, gain,
                                        gt if oracle else None, cal)
        out[f"far{far}_s{smooth}_g{gain}_{cal}{'_oracle' if oracle else ''}"] = error(corrected)
        if cal != "none":
            out.setdefault("calibration", {})[cal + str(far)] = info.get("bias"), info.get("slope")
    return out


def screen_report(rows: list[dict]) -> None:
    base = np.array([r["ifm_raw"] for r in rows])
    print(f"{len(rows)} cuts; IFM raw {1000 * base.mean():.1f}")
    print("| correction | IFM raw corrected | change | better / worse (> 0.5) | largest loss |")
    print("|---|---|---|---|---|")
    for key in [k for k in rows[0] if k.startswith("far")]:
        if not all(key in r for r in rows):
            continue
        v = np.array([r[key] for r in rows])
        d = 1000 * (v - base)
        print(f"| {key} | {1000 * v.mean():.1f} | {100 * (v.mean() / base.mean() - 1):+.1f} % | "
              f"{(d < -0.5).sum()} / {(d > 0.5).sum()} | {max(d.max(), 0):+.1f} |")


def report(paths: list[str], min_landmarks: int = 2) -> None:
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["landmarks"] >= min_landmarks]
    if "product" not in rows[0]:
        screen_report(rows)
        return
    base = np.array([r["product"] for r in rows])
    raw_mean = 1000 * np.mean([r["ifm_raw"] for r in rows])
    print(f"{len(rows)} cuts; product (replayed) {1000 * base.mean():.1f}; IFM raw {raw_mean:.1f}; "
          f"keep-start off {1000 * np.mean([r['keep_off'] for r in rows]):.1f}")
    sv = [r["residual_vs_slide"] for r in rows if r.get("residual_vs_slide")]
    est, true = np.array([s["est"] for s in sv]), np.array([s["true"] for s in sv])
    print(f"near-cut (< 0.1) residual estimate vs true slide in psi, per cut: corr {np.corrcoef(est, true)[0, 1]:.2f}, "
          f"mean est {1000 * est.mean():+.1f} true {1000 * true.mean():+.1f}; within-cut corr median "
          f"{np.median([s['corr'] for s in sv if s['corr'] is not None]):.2f}")
    print("| variant | IFM raw corrected | answer (replayed) | change | better / worse (> 0.5) | largest loss |")
    print("|---|---|---|---|---|---|")
    for far, smooth, gain in VARIANTS:
        name = f"far{far}_s{smooth}_g{gain}"
        raw = np.array([r[name]["raw"] for r in rows])
        v = np.array([r[name]["answer"] for r in rows])
        d = 1000 * (v - base)
        print(f"| {name} | {1000 * raw.mean():.1f} | {1000 * v.mean():.1f} | "
              f"{100 * (v.mean() / base.mean() - 1):+.1f} % | {(d < -0.5).sum()} / {(d > 0.5).sum()} | "
              f"{max(d.max(), 0):+.1f} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("records", nargs="*")
    ap.add_argument("--maps")
    ap.add_argument("--tag", default="")
    ap.add_argument("--out")
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--screen", action="store_true", help="raw errors of the SCREEN grid only (cheap)")
    ap.add_argument("--report", nargs="+")
    ap.add_argument("--min-landmarks", type=int, default=2)
    args = ap.parse_args(argv)
    if args.report:
        report(args.report, args.min_landmarks)
        return
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    evaluator = ic.Evaluator()
    count = 0
    for path in args.records:  # (round 14's hole records have no seed: the target's number is its seed)
        for rec in ic.pending_records(path, out, lambda r: (r["source"], r["target"], r.get("seed", r["target"]))):
            rec.setdefault("seed", rec["target"])
            if rec["landmarks"] < args.min_landmarks:
                continue
            if args.limit and count >= args.limit:
                return
            count += 1
            row = (screen if args.screen else replay)(rec, Path(args.maps), evaluator, args.tag)
            ic.append_record(row, out)
            if args.screen:
                print(f"{row['source']:03d}->{row['target']:03d} lm {row['landmarks']} ifm {1000 * row['ifm_raw']:.1f} "
                      + " ".join(f"{1000 * v:.1f}" for k, v in row.items() if k.startswith("far"))
                      + f" {row.get('calibration')}", flush=True)
                continue
            print(f"{row['source']:03d}->{row['target']:03d} lm {row['landmarks']} product {1000 * row['product']:.1f} "
                  + " ".join(f"{1000 * row[f'far{a}_s{b}_g{c}']['answer']:.1f}" for a, b, c in VARIANTS), flush=True)


if __name__ == "__main__":
    main()
