"""No-ground-truth scores of a partial target's start and IFM result, for the keep-start test (round 16).

``keep_better_start`` replaces IFM's result on a partial target by its start when the result's
geodesic distortion (:class:`corrkit.partial_select.MapDistortion`) exceeds the start's by more than
``KEEP_START_GAP``. Round 15 saw IFM make good 2-landmark starts worse without the test firing. For
every record of a ``plane15_flips.py`` run and its saved maps (``start``, ``final``) this script
computes, for the start and for the result, the product's distortion and finer statistics of the same
residuals ``|d_F(f(a), f(v)) - s d_P(a, v)|`` (samples ``a``, part vertices ``v``): the share of pairs
whose residual is gross (over ``GROSS`` √area of the full shape), the share of the part's area whose
mean residual is gross, the far-pair distortion, and the side agreement. It also records the
ground-truth error of both maps and of both after the product's boundary re-match, and the result's
error in bands of distance to the cut.

A run made with ``--ifm '{"partial_keep_start": false, "partial_boundary": false}'`` saves IFM's raw
result (``--raw``): the product's answer is then replayed exactly. In a product run the saved final
map is the product's answer; where keep-start fired, IFM's raw result is unknown (``kept`` records).

    python benchmarks/plane16_scores.py benchmarks/results/plane16/fresh_seed8_raw.jsonl --maps /tmp/plane16/A \
        --raw --out benchmarks/results/plane16/fresh_seed8_scores.jsonl
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import plane15_flips as pf  # noqa: E402
from partial_shapes import kept_error  # noqa: E402

#: A residual over this many sqrt(area) of the full shape counts as gross (a misplaced match).
GROSS = (0.05, 0.1, 0.2)
#: Distance-to-cut bands of the error profile, in sqrt(area) of the full body (the part's over the ratio).
BANDS = (0.0, 0.05, 0.1, 0.2, 0.3, np.inf)


def residual_scores(scorer, land: np.ndarray, unit_F: float) -> dict:
    """The distortion statistics of ``land`` (module docstring) from a ``MapDistortion``'s samples."""
    land = np.asarray(land, dtype=np.int64)
    D_F = scorer._full.distances(land[scorer.samples])[:, land]
    ok = scorer._far & np.isfinite(D_F)
    s = float(np.median(D_F[ok] / scorer.D_P[ok]))
    both = np.isfinite(D_F) & np.isfinite(scorer.D_P)
    R = np.where(both, np.abs(D_F - s * scorer.D_P), np.nan)
    scaled = s * scorer.D_P[both]
    out = {"distortion": float(np.nanmean(R) / scaled.mean()),
           "far": float(np.nanmean(R[ok]) / float((s * scorer.D_P[ok]).mean())),
           "orientation": scorer.orientation(land)}
    per_vertex = np.nanmean(R, axis=0) / unit_F
    w = scorer.mass / scorer.mass.sum()
    for g in GROSS:
        out[f"pairs_{g}"] = float(np.nanmean(R / unit_F > g))
        out[f"area_{g}"] = float(w[per_vertex > g].sum())
    return out


def band_profile(part, ratio: float, err: np.ndarray) -> list:
    """``[(mean error, area share)]`` of a per-vertex error in the distance-to-cut bands :data:`BANDS`."""
    from corrkit.partial_band import boundary_distance

    unit_P = float(np.sqrt(part.area / min(max(float(ratio), 0.25), 1.0)))
    d = boundary_distance(part) / unit_P
    w = np.asarray(part.mass, float)
    out = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True):
        m = (d >= lo) & (d < hi) & np.isfinite(err)
        out.append([float(err[m].mean()) if m.any() else None, float(w[m].sum() / w.sum())])
    return out


def score_record(rec: dict, maps: Path, evaluator, raw: bool, tag: str = "") -> dict:
    """The scores, errors and error profile of one record (module docstring)."""
    from corrkit.partial_band import boundary_rematch
    from corrkit.partial_select import MapDistortion

    pf.CUT = rec.get("cut", "plane")
    i, t, seed = rec["source"], rec["target"], rec["seed"]
    M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
    names = (f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz", f"maps_{i:03d}_{t:03d}_{seed}{tag}.npz")
    saved = np.load(next(maps / n for n in names if (maps / n).is_file()))
    start, final = saved["start"].astype(np.int64), saved["final"].astype(np.int64)
    error = kept_error(evaluator, i, M, gt)
    D = evaluator.distances(i)
    ok = gt >= 0

    def per_vertex(p2p):
        e = np.full(len(p2p), np.nan)
        e[ok] = D[gt[ok], p2p[ok]] / np.sqrt(M.area)
        return e

    plain = MapDistortion(T, M)  # the product's scorer (no landmarks)
    sided = MapDistortion(T, M, lm_part=lm[:, 1], lm_full=lm[:, 0]) if len(lm) >= 2 else plain
    unit_F = float(np.sqrt(M.area))
    out = {k: rec.get(k) for k in ("source", "target", "seed", "cut", "landmarks", "ratio", "start_name")}
    out["kept_in_run"] = bool((rec.get("start_check") or {}).get("kept_start"))
    out["raw"] = raw
    for name, p2p in (("start", start), ("ifm", final)):
        sc = residual_scores(sided, p2p, unit_F)
        sc["distortion_product"] = plain(p2p)
        out[f"{name}_scores"] = sc
        out[f"{name}_error"] = error(p2p)
    if raw:
        ratio = rec["ratio"]
        lm_t = lm[:, 1] if len(lm) else None
        lm_s = lm[:, 0] if len(lm) else None
        for name, p2p in (("start", start), ("ifm", final)):
            land, _ = boundary_rematch(T, M, p2p, ratio, lm_t, lm_s)
            out[f"{name}_boundary_error"] = error(land)
            if name == "ifm":
                out["ifm_profile"] = band_profile(T, ratio, per_vertex(land))
            else:
                out["start_profile"] = band_profile(T, ratio, per_vertex(land))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("records")
    ap.add_argument("--maps", required=True)
    ap.add_argument("--raw", action="store_true", help="the run saved IFM's raw result (keep-start and boundary off)")
    ap.add_argument("--tag", default="", help="the map files' suffix, e.g. _partial_hypotheses-branched")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    evaluator = ic.Evaluator()
    for rec in ic.pending_records(args.records, out):
        row = score_record(rec, Path(args.maps), evaluator, args.raw, args.tag)
        ic.append_record(row, out)
        s, f = row["start_scores"], row["ifm_scores"]
        print(f"{row['source']:03d}->{row['target']:03d} lm {row['landmarks']} start {1000 * row['start_error']:6.1f} "
              f"ifm {1000 * row['ifm_error']:6.1f} dist {s['distortion_product']:.4f} {f['distortion_product']:.4f} "
              f"area0.1 {s['area_0.1']:.3f} {f['area_0.1']:.3f}", flush=True)


if __name__ == "__main__":
    main()
