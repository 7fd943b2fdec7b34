"""The mean confidence of the app's initial map (step 0) on training pairs, right and wrong (round 17).

The app shows a hint ("add 2-3 landmarks (L), or Suggest (S)") after a Step whose initial map has
a low mean confidence (``corrkit.confidence.map_confidence``, as the run's step 0 computes it). This
script measures, on FAUST_r training pairs (0-79, ``ifm_common.train_pairs(seed=17)``), the initial
map of the ``fmap`` initialiser with its defaults (what the app's Step does) in four cases per pair
``(i, j)``:

- ``complete``: shape i -> shape j, no landmarks (the automatic start: right, or flipped);
- ``partial_source``: shape i cut by a horizontal plane to 70 % of its area (legs removed,
  ``cut_by_plane`` direction -y) -> shape j, no landmarks (user16's scrambled start);
- ``partial_source_lm``: the same with the benchmark's landmarks that the cut kept;
- ``partial_target``: shape i -> the cut of shape j, no landmarks.

Per record: the mean confidence, the mean geodesic error (x 1e-3 sqrt(area) of the full source
mesh, every 10th ``.vts`` row whose vertices both have a counterpart; the rows a partial map marks
``-1`` are left out and counted) and the seconds. One thread; resumable (records already in the
output are skipped). The threshold is chosen from these records in docs/studies/app17.md.

    python benchmarks/app17_start_hint.py --pairs 12 --out benchmarks/results/app17/start_hint.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402

CASES = ("complete", "partial_source", "partial_source_lm", "partial_target")
DOWN = np.array([0.0, -1.0, 0.0])  # the cut keeps the upper body (legs removed), as user16's cut_010


def cut(i: int):
    """``(part, kept)``: shape i cut to 70 % of its area, and the full shape's index of each part vertex."""
    from corrkit.derive import cut_by_plane
    from corrkit.shape import Shape

    M = ic.load_shape(i)
    V, F, kept = cut_by_plane(M.vertices, M.faces, 0.7, direction=DOWN)
    return Shape(V, F, f"cut_{i:03d}"), kept


def inverse(kept: np.ndarray, n: int) -> np.ndarray:
    """Full-shape vertex -> part vertex (``-1`` where cut away)."""
    inv = -np.ones(n, np.int64)
    inv[kept] = np.arange(len(kept))
    return inv


def measure(i: int, j: int, case: str) -> dict:
    """One initial map of the pair in ``case``: its mean confidence and mean error."""
    from corrkit.confidence import map_confidence
    from corrkit.evaluation import geodesic_solver
    from corrkit.pipeline import initial_map

    M, N = ic.load_shape(i), ic.load_shape(j)
    vs, vt = ic.gt_rows(i), ic.gt_rows(j)
    rows = np.arange(0, len(vs), 10)
    src_of = np.arange(M.n_vertices)  # source map index -> full shape i's vertex
    tgt_row = vt[rows]  # the target vertex of each row in the map's target (-1: cut away)
    src_ok = np.ones(len(rows), bool)
    landmarks = None
    S, T = M, N
    if case.startswith("partial_source"):
        S, kept = cut(i)
        src_of = kept
        src_ok = inverse(kept, M.n_vertices)[vs[rows]] >= 0
        if case.endswith("_lm"):
            lm = ic.landmarks(i, j)
            inv = inverse(kept, M.n_vertices)
            keep = inv[lm[:, 0]] >= 0
            landmarks = np.stack([inv[lm[keep, 0]], lm[keep, 1]], axis=1)
    elif case == "partial_target":
        T, kept_t = cut(j)
        tgt_row = inverse(kept_t, N.n_vertices)[vt[rows]]
    t0 = time.perf_counter()
    init = initial_map(S, T, landmarks, "fmap", {})
    seconds = time.perf_counter() - t0
    conf = map_confidence(S, T, init.p2p, init.C, landmarks)
    p2p = np.asarray(init.p2p, np.int64)
    use = src_ok & (tgt_row >= 0)
    p = np.full(len(rows), -1, np.int64)
    p[use] = p2p[tgt_row[use]]
    ok = use & (p >= 0)
    D = geodesic_solver(M).distances(vs[rows[ok]]) / np.sqrt(M.area)
    err = D[np.arange(int(ok.sum())), src_of[p[ok]]]
    return {"i": i, "j": j, "case": case, "landmarks": 0 if landmarks is None else len(landmarks),
            "mean_confidence": float(np.mean(conf)), "error": float(1000 * err.mean()) if len(err) else float("nan"),
            "rows": int(ok.sum()), "rows_marked_unmatched": int((use & (p < 0)).sum()),
            "unmatched": int((p2p < 0).sum()), "n_target": int(T.n_vertices), "seconds": round(seconds, 1)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=12)
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=CASES)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    done = ic.recorded_keys(args.out, lambda r: (r["i"], r["j"], r["case"]))
    for i, j in ic.train_pairs(args.pairs, seed=17):
        for case in args.cases:
            if (i, j, case) in done:
                continue
            try:
                rec = measure(i, j, case)
            except Exception as exc:  # noqa: BLE001 - a failed start is a result here
                rec = {"i": i, "j": j, "case": case, "failed": str(exc)[:200]}
            ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
