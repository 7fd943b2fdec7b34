"""A partial mesh against a full mesh and against the same shape's vertex cloud (round 16, training pairs).

Each source is FAUST_r shape ``i`` cut by a horizontal plane to 70 % of its area (the legs removed,
:func:`corrkit.derive.cut_by_plane` with direction -y); the target is shape ``i + 1`` as a mesh, as
its vertex cloud with ``partial=source``, and as its vertex cloud matched as complete. Landmarks:
those of the benchmark's 5 (``.vts`` rows 1, 4537, 307, 3, 783) that the cut kept. IFM with the
defaults, one thread. Printed per run: the mean geodesic error on the kept part (x 1e-3
sqrt(area) of the full source mesh, every 5th ``.vts`` row whose target has a counterpart) and the
precision and recall of the ``-1`` marks at those rows. See docs/studies/user16.md.

    python benchmarks/user16_mixed_partial.py 10 20 30
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def run_pair(i: int, j: int) -> None:
    """Print the three runs of source cut ``i`` against target ``j``."""
    from corrkit.derive import cut_by_plane
    from corrkit.evaluation import geodesic_solver
    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    M, N = ic.load_shape(i), ic.load_shape(j)
    lm = ic.landmarks(i, j)
    V, F, kept = cut_by_plane(M.vertices, M.faces, 0.7, direction=np.array([0.0, -1.0, 0.0]))
    inv = -np.ones(M.n_vertices, np.int64)
    inv[kept] = np.arange(len(kept))
    keep = inv[lm[:, 0]] >= 0
    landmarks = np.stack([inv[lm[keep, 0]], lm[keep, 1]], axis=1)
    part = Shape(V, F, f"cut_{i:03d}")
    vs, vt = ic.gt_rows(i), ic.gt_rows(j)
    rows = np.arange(0, len(vs), 5)
    D = geodesic_solver(M).distances(vs[rows]) / np.sqrt(M.area)
    truly = inv[vs[rows]] < 0
    targets = [("mesh", N, {}), ("vertex cloud, partial=source", Shape(N.vertices, None, f"cloud_{j:03d}"),
                                 {"partial": "source"}),
               ("vertex cloud, auto (matched as complete)", Shape(N.vertices, None, f"cloud_{j:03d}"), {})]
    for name, target, params in targets:
        t = time.perf_counter()
        try:
            r = run_match(part, target, landmarks, "fmap", params, "ifm", {}, threads=1)
        except Exception as exc:  # noqa: BLE001 - a failed run is a result here
            print(f"{i:03d} -> {j:03d} {name}: failed: {str(exc)[:120]}", flush=True)
            continue
        p = r.p2p[vt[rows]]
        ok = ~truly & (p >= 0)
        err = D[np.flatnonzero(ok), kept[p[ok]]]
        marked = p < 0
        hit = int((truly & marked).sum())
        print(f"{i:03d} -> {j:03d} {name}: {len(landmarks)} landmarks, error on the kept part {1000 * err.mean():.1f}, "
              f"-1 precision {hit / max(int(marked.sum()), 1):.2f} recall {hit / max(int(truly.sum()), 1):.2f}, "
              f"{time.perf_counter() - t:.0f} s", flush=True)


def main(argv: list[str] | None = None) -> None:
    warnings.simplefilter("ignore")
    for i in [int(a) for a in (argv or sys.argv[1:] or ["10", "20", "30"])]:
        if not 0 <= i < 79:
            raise SystemExit("training shapes only: 0..78 (the target is i + 1)")
        run_pair(i, i + 1)


if __name__ == "__main__":
    main()
