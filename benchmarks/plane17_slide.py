"""The shape of a plane-cut map's error next to the cut: slide, shear or noise (round 17, issue 14).

For every record of a ``plane15_flips.py`` run and its saved maps (``start``, ``final``) this script
decomposes the error of each part vertex ``j`` on the source, where the map sends ``j`` to ``p(j)``
and the ground truth to ``g(j)``:

- ``R``, the source region the part covers: every source vertex takes the side (kept or cut away)
  of the nearest source vertex that the ground truth pairs with a target vertex.
- ``d_R``: the signed geodesic distance on the source to ``R``'s boundary (all-pairs heat-method
  geodesics of the evaluator), positive inside ``R``. **Slide** ``d_R(p(j)) - d_R(g(j))``: negative
  when the match lies nearer the cut's image than the truth (the kept part's image spills towards
  and over the cut: too large), positive when it lies farther inside (the image too small).
- The 3D error vector ``E = X[p(j)] - X[g(j)]`` split in the frame at ``g(j)``: ``n`` the unit
  gradient of ``d_R`` (pointing into ``R``), ``nu`` the surface normal, ``tau = nu x n`` (along the
  cut's image, one sense of circulation per loop of the boundary). A consistent ``E . tau`` on a loop
  is a shear / twist about the body axis there; a consistent ``E . n`` a slide.
- **Coherence**: ``|mean E| / mean |E|`` over the part vertices within ``0.05`` √area of the truth
  point (geodesic on the source): near 1 a smooth systematic displacement, near 0 noise.
- The truth's own agreement of the boundary distances: ``d_N(j, dN)`` (the part, in the full
  body's √area, as the band step scales it) against ``d_R(g(j))`` (source √area), and the map's
  ``d_R(p(j))``.

Everything is reported in the distance-to-cut bands of ``plane16_scores.BANDS``, one JSON line per
record with per-band means; ``--report`` prints the tables.

    python benchmarks/plane17_slide.py benchmarks/results/plane16/fresh_seed8_raw.jsonl --maps /tmp/plane16/A \
        --tag _partial_keep_start-False_partial_boundary-False --out benchmarks/results/plane17/slide_seed8.jsonl
    python benchmarks/plane17_slide.py --report benchmarks/results/plane17/slide_seed8.jsonl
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
from plane16_scores import BANDS  # noqa: E402
from point_clouds import correspondence_lines  # noqa: E402

#: Radius (source √area) of the neighbourhood over which the error vectors' coherence is taken.
COHERENCE_RADIUS = 0.05


def source_region(i: int, t: int, kept: np.ndarray) -> np.ndarray:
    """``(n_source,) bool``: the source vertices whose truth point lies on the kept part of target t."""
    from scipy.spatial import cKDTree

    M = ic.load_shape(i)
    to_target = correspondence_lines(t, i)  # source vertex -> a target vertex (the same point), or -1
    keep = np.zeros(ic.load_shape(t).n_vertices, bool)
    keep[kept] = True
    known = np.flatnonzero(to_target >= 0)
    side = keep[to_target[known]]
    nearest = cKDTree(M.vertices[known]).query(M.vertices)[1]
    return side[nearest]


def signed_distance(M, inside: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Signed geodesic distance (user units) to the boundary of ``inside``, positive inside.

    The boundary is the set of vertices of either side with a neighbour on the other; its own
    vertices get ``+-`` half the mean edge length so that the sign is never lost.
    """
    from corrkit.geometry import edges

    E = edges(np.asarray(M.faces, dtype=np.int64))
    cross = inside[E[:, 0]] != inside[E[:, 1]]
    bnd = np.unique(E[cross].ravel())
    d = D[:, bnd].min(axis=1) + 0.5 * M.mean_edge_length
    return np.where(inside, d, -d), bnd


def vertex_gradients(M, f: np.ndarray) -> np.ndarray:
    """``(n, 3)`` unit tangent gradients of the vertex function ``f`` (area-weighted face gradients)."""
    import scipy.sparse as sp

    from corrkit.geometry import gradient_operator

    G, area = gradient_operator(M.vertices, M.faces)
    g = (G @ f).reshape(-1, 3) * area[:, None]
    F = np.asarray(M.faces)
    A = sp.coo_matrix((np.ones(F.size), (F.ravel(), np.repeat(np.arange(len(F)), 3))),
                      shape=(M.n_vertices, len(F))).tocsr()
    v = A @ g
    nu = M.normals
    v -= (v * nu).sum(axis=1, keepdims=True) * nu
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


def decompose(rec: dict, maps: Path, evaluator, tag: str) -> dict:
    """One record's per-band statistics (module docstring) for the start and the result."""
    from corrkit.partial_band import boundary_distance

    pf.CUT = rec.get("cut", "plane")
    i, t, seed = rec["source"], rec["target"], rec["seed"]
    M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
    _, kept, _ = pf.cut_with_seed(t, seed)
    saved = np.load(maps / f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz")
    D = evaluator.distances(i)
    unit_F = float(np.sqrt(M.area))
    ratio = min(max(float(rec["ratio"]), 0.25), 1.0)
    unit_P = float(np.sqrt(T.area / ratio))
    inside = source_region(i, t, kept)
    dR, _ = signed_distance(M, inside, D)
    n = vertex_gradients(M, dR)
    nu = M.normals
    tau = np.cross(nu, n)
    dN = boundary_distance(T) / unit_P
    ok = np.flatnonzero(gt >= 0)
    g = gt[ok]
    band = np.digitize(dN[ok], BANDS[1:-1])
    w = np.asarray(T.mass, float)[ok]
    out = {k: rec.get(k) for k in ("source", "target", "seed", "cut", "landmarks", "ratio")}
    out["region_area"] = float(M.mass[inside].sum() / M.mass.sum())
    out["truth_dR"] = [float(np.average(dR[g][band == b] / unit_F, weights=w[band == b]))
                       if (band == b).any() else None for b in range(len(BANDS) - 1)]
    out["dN"] = [float(np.average(dN[ok][band == b], weights=w[band == b]))
                 if (band == b).any() else None for b in range(len(BANDS) - 1)]
    near_truth = D[np.ix_(g, g)] < COHERENCE_RADIUS * unit_F  # (k, k): part vertices near each other's truth
    for name in ("start", "final"):
        p = saved[name].astype(np.int64)[ok]
        err = D[g, p] / unit_F
        slide = (dR[p] - dR[g]) / unit_F
        E = (M.vertices[p] - M.vertices[g]) / unit_F
        en, et = (E * n[g]).sum(axis=1), (E * tau[g]).sum(axis=1)
        norm = np.linalg.norm(E, axis=1)
        mean_vec = (near_truth.astype(float) @ E) / near_truth.sum(axis=1, keepdims=True)
        rows = []
        for b in range(len(BANDS) - 1):
            m = band == b
            if not m.any():
                rows.append(None)
                continue
            wb = w[m] / w[m].sum()
            rows.append({
                "error": float(wb @ err[m]), "slide": float(wb @ slide[m]), "abs_slide": float(wb @ np.abs(slide[m])),
                "outside": float(wb @ (dR[p][m] < 0)), "map_dR": float(wb @ (dR[p][m] / unit_F)),
                "en": float(wb @ en[m]), "et": float(wb @ et[m]), "chord": float(wb @ norm[m]),
                "rms_n": float(np.sqrt(wb @ en[m] ** 2)), "rms_t": float(np.sqrt(wb @ et[m] ** 2)),
                "rms": float(np.sqrt(wb @ norm[m] ** 2)),
                "coherence": float(np.linalg.norm(wb @ mean_vec[m]) / max(wb @ norm[m], 1e-12)),
                "local_coherence": float(wb @ (np.linalg.norm(mean_vec[m], axis=1)
                                               / np.maximum(near_truth[m] @ norm / near_truth[m].sum(axis=1), 1e-12))),
            })
        out[name] = rows
        out[f"{name}_error"] = float(np.mean(err))
    return out


def report(paths: list[str], min_landmarks: int = 2) -> None:
    """Tables of the per-band means over cuts (module docstring)."""
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["landmarks"] >= min_landmarks]
    result, start = (1000 * np.mean([r[k] for r in rows]) for k in ("final_error", "start_error"))
    print(f"{len(rows)} cuts; result {result:.1f}, start {start:.1f}; "
          f"region area {np.mean([r['region_area'] for r in rows]):.3f}")
    nb = len(BANDS) - 1

    def band_mean(name, key, b, f=lambda v: v):
        vals = [f(r[name][b][key]) for r in rows if r[name][b] is not None]
        return 1000 * float(np.mean(vals))

    for name in ("final", "start"):
        print(f"\n{name} (10^-3 sqrt(area); slide = d_R(map) - d_R(truth), < 0: towards / over the cut's image)")
        print("| band | error | chord | slide | |slide| per cut | abs slide | share outside R | E.n | rms E.n | E.tau "
              "| |E.tau| per cut | rms E.tau | rms |E| | coherence (band) | local coherence |")
        print("|" + "---|" * 15)
        for b in range(nb):
            hi = "" if not np.isfinite(BANDS[b + 1]) else f"{BANDS[b + 1]:.2f}"
            out = [band_mean(name, "error", b), band_mean(name, "chord", b), band_mean(name, "slide", b),
                   band_mean(name, "slide", b, abs), band_mean(name, "abs_slide", b)]
            outside = np.mean([r[name][b]["outside"] for r in rows if r[name][b] is not None])
            rest = [band_mean(name, "en", b), band_mean(name, "rms_n", b), band_mean(name, "et", b),
                    band_mean(name, "et", b, abs), band_mean(name, "rms_t", b), band_mean(name, "rms", b)]
            coh = [np.mean([r[name][b][k] for r in rows if r[name][b] is not None])
                   for k in ("coherence", "local_coherence")]
            print(f"| {BANDS[b]:.2f}–{hi} | " + " | ".join(f"{v:.1f}" for v in out) + f" | {outside:.3f} | "
                  + " | ".join(f"{v:.1f}" for v in rest) + f" | {coh[0]:.2f} | {coh[1]:.2f} |")
    print("\nboundary distances (sqrt(area)): part d_N, truth d_R(g), result d_R(p)")
    for b in range(nb):
        dn = np.mean([r["dN"][b] for r in rows if r["dN"][b] is not None])
        tr = np.mean([r["truth_dR"][b] for r in rows if r["truth_dR"][b] is not None])
        mp = np.mean([r["final"][b]["map_dR"] for r in rows if r["final"][b] is not None])
        print(f"band {b}: d_N {dn:.3f}  truth d_R {tr:.3f}  result d_R {mp:.3f}")
    sl = np.array([[r["final"][b]["slide"] if r["final"][b] else np.nan for b in range(nb)] for r in rows])
    print("\ncuts whose result slides towards the cut (slide < -0.005) / away (> 0.005), per band:")
    for b in range(nb):
        col = sl[:, b][np.isfinite(sl[:, b])]
        print(f"band {b}: {(col < -0.005).sum()} / {(col > 0.005).sum()} of {len(col)}; "
              f"median {1000 * np.median(col):+.1f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("records", nargs="*")
    ap.add_argument("--maps")
    ap.add_argument("--tag", default="")
    ap.add_argument("--out")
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
    for path in args.records:
        for rec in ic.pending_records(path, out):
            if rec["landmarks"] < args.min_landmarks:
                continue
            row = decompose(rec, Path(args.maps), evaluator, args.tag)
            ic.append_record(row, out)
            f = row["final"]
            print(f"{row['source']:03d}->{row['target']:03d} lm {row['landmarks']} "
                  f"result {1000 * row['final_error']:.1f} slide by band "
                  + " ".join(f"{1000 * x['slide']:+.1f}" if x else "-" for x in f), flush=True)


if __name__ == "__main__":
    main()
