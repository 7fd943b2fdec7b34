"""The area ratio behind a plane-cut map's slide: estimators, and IFM re-run from the saved start (round 17).

``plane17_slide.py`` found IFM's near-cut slide tied to the error of the area ratio IFM is given
(read off the start by :func:`corrkit.partial.map_area_ratio`, raised by ``RATIO_MARGIN``): a ratio
too large makes the kept part's image spill over the cut. This script

- ``--estimators``: compares, per record, the ratio used with the truth (the source's area whose
  ground-truth points lie on the kept part, ``plane17_slide.source_region``) and with other
  estimates read off the start or off IFM's raw result;
- ``--rerun``: runs the product's IFM (``partial=target``, keep-start and the band step off) from the
  run's saved start (``corrkit.partial_refine.init_from_map``, ``k = 30`` as the product's initialiser)
  with each ratio of :data:`RATIOS`, and scores the raw result, ``boundary(result)`` and the product's
  replay ``boundary(keep(start, result))``. The ``used`` row must reproduce the saved raw result.

    python benchmarks/plane17_ratio.py --estimators benchmarks/results/plane16/fresh_seed8_raw.jsonl \
        --maps /tmp/plane16/A --tag _partial_keep_start-False_partial_boundary-False \
        --out benchmarks/results/plane17/ratio_est_seed8.jsonl
    python benchmarks/plane17_ratio.py --rerun benchmarks/results/plane16/fresh_seed8_raw.jsonl --maps /tmp/plane16/A \
        --tag _partial_keep_start-False_partial_boundary-False --limit 8 --ratios saved,truth \
        --out benchmarks/results/plane17/ratio_rerun_seed8.jsonl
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
MARGIN = 0.08  # corrkit.partial_init.RATIO_MARGIN
#: The ratios IFM is re-run with: name -> rule(record, estimates).
RATIOS = {
    "saved": lambda rec, est: (rec["ratio"], None),  # the run's own raw result, not re-run
    "used": lambda rec, est: (rec["ratio"], None),
    "truth": lambda rec, est: (est["truth"], None),
    "truth_indicator": lambda rec, est: (rec["ratio"], est["truth"]),  # only the part indicator's area
    "truth_scale": lambda rec, est: (est["truth"], rec["ratio"]),  # the scale and sizes, not the indicator
    "no_margin": lambda rec, est: (est["start_read"], None),
    "cover2": lambda rec, est: (est["start_cover2"], None),  # the start's image grown by two edge rings
    "cover_edges": lambda rec, est: (est["start_cover_edges"], None),  # ... by 2.5 of the part's mean edges
}


def radius_cover(M, T, land: np.ndarray, ratio: float, edges: float = 2.5) -> float:
    """The share of ``M``'s area within ``edges`` of the part's mean edge lengths (in ``M``'s units through
    the length scale of ``ratio``; edge-graph distances) of the vertices ``land`` hits
    (``plane17_cover_radius.py``)."""
    from scipy.sparse.csgraph import dijkstra

    from corrkit.map_scores import edge_graph

    h = T.mean_edge_length * np.sqrt(M.area * ratio / T.area)
    d = dijkstra(edge_graph(M), directed=False, indices=np.unique(land), min_only=True, limit=2 * edges * h)
    return float(M.mass[d <= edges * h].sum() / M.mass.sum())


def image_cover(M, land: np.ndarray, rings: int = 2) -> float:
    """The share of ``M``'s area within ``rings`` edge rings of the vertices ``land`` hits."""
    import scipy.sparse as sp

    from corrkit.geometry import edges

    E = edges(np.asarray(M.faces, dtype=np.int64))
    n = M.n_vertices
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])), shape=(n, n)).tocsr()
    hit = np.zeros(n, bool)
    hit[land] = True
    for _ in range(int(rings)):
        hit = hit | (A @ hit.astype(float) > 0)
    return float(M.mass[hit].sum() / M.mass.sum())


def load(rec: dict, maps: Path, tag: str):
    pf.CUT = rec.get("cut", "plane")
    i, t, seed = rec["source"], rec["target"], rec["seed"]
    M, T, lm, gt, _ = pf.cut_pair(i, t, seed)
    saved = np.load(maps / f"maps_{pf.CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz")
    return M, T, lm, gt, saved["start"].astype(np.int64), saved["final"].astype(np.int64)


def estimates(rec: dict, M, T, start: np.ndarray, ifm: np.ndarray) -> dict:
    """The ratio's truth and estimates (module docstring)."""
    from plane17_slide import source_region

    from corrkit.partial import map_area_ratio

    _, kept, _ = pf.cut_with_seed(rec["target"], rec["seed"])
    inside = source_region(rec["source"], rec["target"], kept)
    part = np.arange(T.n_vertices)
    return {"truth": float(M.mass[inside].sum() / M.mass.sum()), "used": float(rec["ratio"]),
            "start_read": float(map_area_ratio(T, M, part, start)), "ifm_read": float(map_area_ratio(T, M, part, ifm)),
            "measured": float(T.area / M.area), "start_cover2": image_cover(M, start, 2),
            "ifm_cover0": image_cover(M, ifm, 0), "start_cover_edges": radius_cover(M, T, start, rec["ratio"])}


def rerun_ifm(M, T, lm: np.ndarray, start: np.ndarray, ratio: float,
              indicator_ratio: float | None = None) -> np.ndarray:
    """The product's IFM on a partial target from the saved ``start`` with area ratio ``ratio`` (raw result).

    ``indicator_ratio``: the part indicator keeps this share of the source's area instead (the part's
    scale and the slanted sizes keep ``ratio``), to tell which use of the ratio moves the map.
    """
    import corrkit.partial_refine as pr
    from corrkit.ifm import ifm_refiner
    from corrkit.partial import Partiality, PartIndicator

    ratio = float(min(max(ratio, 0.25), 1.0))
    init = pr.init_from_map(M, T, start, Partiality("target", ratio), 30, lm)
    if indicator_ratio is not None:
        r_ind = float(min(max(indicator_ratio, 0.25), 1.0))
        hits = np.bincount(start, weights=T.mass, minlength=M.n_vertices)
        init.info["indicator"] = PartIndicator(M, r_ind).update(hits)
        pr.PartIndicator = lambda full, _ratio, *a, **k: PartIndicator(full, r_ind, *a, **k)
    try:
        last = None
        for state in ifm_refiner(M, T, init, partial="target", partial_ratio=ratio, partial_keep_start=False,
                                 partial_boundary=False):
            last = state
    finally:
        pr.PartIndicator = PartIndicator
    return np.asarray(last.p2p, dtype=np.int64)


def report(paths: list[str]) -> None:
    """Per-variant means of a ``--rerun`` output against the saved run (``saved``, else ``used``), cut by cut."""
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    names = [k for k in RATIOS if all(k in r for r in rows)]
    ref = "saved" if all("saved" in r for r in rows) else "used"  # hole records: re-run with the used ratio
    base = np.array([r[ref]["answer"] for r in rows])
    truth = np.array([r["ratios"]["truth"] for r in rows])
    print(f"{len(rows)} cuts")
    print("| ratio given to IFM | abs ratio error | IFM raw | product's answer (replayed) | change "
          "| better / worse (> 0.5) | largest loss |")
    print("|---|---|---|---|---|---|---|")
    for n in names:
        v = np.array([r[n]["answer"] for r in rows])
        raw = np.array([r[n]["raw"] for r in rows])
        ind = [r[n].get("indicator_ratio") for r in rows]
        err = np.abs(np.array([r[n]["ratio"] if i is None else i for r, i in zip(rows, ind, strict=True)]) - truth)
        d = 1000 * (v - base)
        print(f"| {n} | {err.mean():.3f} | {1000 * raw.mean():.1f} | {1000 * v.mean():.1f} | "
              f"{100 * (v.mean() / base.mean() - 1):+.1f} % | {(d < -0.5).sum()} / {(d > 0.5).sum()} | "
              f"{max(d.max(), 0):+.1f} |")
    if "used" in names:
        print("re-run with the used ratio reproduces the saved map:", all(r["used"]["same_as_saved"] for r in rows))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("records", nargs="+")
    ap.add_argument("--maps")
    ap.add_argument("--report", action="store_true", help="tables of --rerun outputs (the records)")
    ap.add_argument("--tag", default="")
    ap.add_argument("--out")
    ap.add_argument("--estimators", action="store_true")
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--ratios", default=",".join(RATIOS))
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--min-landmarks", type=int, default=2)
    args = ap.parse_args(argv)
    if args.report:
        report(args.records)
        return
    from corrkit.partial_band import boundary_rematch
    from corrkit.partial_select import MapDistortion
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    evaluator = ic.Evaluator()
    count = 0
    for path in args.records:
        for rec in ic.pending_records(path, out):
            if rec["landmarks"] < args.min_landmarks:
                continue
            if args.limit and count >= args.limit:
                return
            count += 1
            M, T, lm, gt, start, ifm = load(rec, Path(args.maps), args.tag)
            est = estimates(rec, M, T, start, ifm)
            row = {k: rec.get(k) for k in ("source", "target", "seed", "cut", "landmarks")}
            row["ratios"] = est
            if args.rerun:
                error = kept_error(evaluator, rec["source"], M, gt)
                score = MapDistortion(T, M)
                d_start = score(start)
                lm_t, lm_s = (lm[:, 1], lm[:, 0]) if len(lm) else (None, None)
                row["saved_raw"] = error(ifm)
                for name in args.ratios.split(","):
                    r, r_ind = RATIOS[name](rec, est)
                    res = ifm if name == "saved" else rerun_ifm(M, T, lm, start, float(r), r_ind)
                    banded = error(boundary_rematch(T, M, res, r, lm_t, lm_s)[0])
                    keep = score(res) - d_start > GAP
                    answer = error(boundary_rematch(T, M, start, r, lm_t, lm_s)[0]) if keep else banded
                    row[name] = {"ratio": r, "indicator_ratio": r_ind, "raw": error(res), "boundary": banded,
                                 "answer": answer, "kept": bool(keep),
                                 "same_as_saved": bool((res == ifm).all()) if name == "used" else None}
            ic.append_record(row, out)
            msg = " ".join(f"{k} {v:.3f}" for k, v in est.items())
            if args.rerun:
                msg += " | " + " ".join(f"{n}: {1000 * row[n]['raw']:.1f}/{1000 * row[n]['answer']:.1f}"
                                        for n in args.ratios.split(","))
            print(f"{row['source']:03d}->{row['target']:03d} lm {row['landmarks']} {msg}", flush=True)


if __name__ == "__main__":
    main()
