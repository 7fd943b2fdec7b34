"""The app's errors against ground truth (``corrkit_app.geodesic.map_errors``): before and after err14.

Usage: ``python benchmarks/evaluation_speed.py [source] [target] [maps] [threads]`` (default FAUST_r
``tr_reg_080 tr_reg_081``, 3 maps, 1 thread; any pair may be timed: this is evaluation, nothing is
chosen on it). In one process, interleaved per map:

- **old**: the pre-err14 path, a full heat-method solve from every distinct ground-truth source vertex
  for every map (``map_errors_per_map`` with the pre-err14 ``HeatGeodesics.distances`` copied below);
- **new**: ``map_errors``, whose distance table is filled at the first map and looked up after.

Prints seconds per map, the ratio old/new over all maps, and the largest difference of the values
(expected 0: bit-identical). Writes ``benchmarks/results/err14/evaluation_speed.json``.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "err14"


def old_distances(self, sources, chunk=None):
    """``HeatGeodesics.distances`` before err14 (masked writes on every chunk), for the baseline."""
    sources = np.atleast_1d(np.asarray(sources, dtype=np.int64))
    n, nf = self.n, self.G.shape[0] // 3
    if chunk is None:
        chunk = max(1, min(1024, int(8_000_000 // max(3 * nf, 1))))
    out = np.empty((len(sources), n))
    for start in range(0, len(sources), chunk):
        src = sources[start : start + chunk]
        c = len(src)
        rhs = np.zeros((n, c))
        rhs[src, np.arange(c)] = 1.0
        u = np.ascontiguousarray(self._heat_solve(rhs))
        grad = (self.G @ u).reshape(nf, 3, c)
        norm = np.sqrt(np.einsum("fdc,fdc->fc", grad, grad))
        tiny = norm <= 1e-300
        norm[tiny] = 1.0
        grad /= -norm[:, None, :]
        grad[np.broadcast_to(tiny[:, None, :], grad.shape)] = 0.0
        div = self._GT_area @ grad.reshape(3 * nf, c)
        phi = np.zeros((n, c))
        if self._poisson is not None:
            phi[self._free] = self._poisson.solve(np.ascontiguousarray(div[self._free]))
        phi -= phi[src, np.arange(c)][None, :]
        np.maximum(phi, 0.0, out=phi)
        if self._n_components > 1:
            phi[self.component[:, None] != self.component[src][None, :]] = np.inf
        out[start : start + c] = phi.T
    return out


def main() -> None:
    args = sys.argv[1:]
    src_name, tgt_name = (args[0], args[1]) if len(args) >= 2 else ("tr_reg_080", "tr_reg_081")
    n_maps = int(args[2]) if len(args) > 2 else 3
    threads = int(args[3]) if len(args) > 3 else 1
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)
    import corrkit_app.geodesic as geo
    from corrkit.geodesics import HeatGeodesics
    from corrkit.ground_truth import read_ground_truth
    from corrkit.shape import Shape

    folder = Path(os.environ.get("CORRKIT_DATASETS", "/work/shared/datasets")) / "faust_r"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (tr_reg_081's two non-manifold edges)
        S, T = Shape.load(folder / f"{src_name}.off"), Shape.load(folder / f"{tgt_name}.off")
    gs, gt = read_ground_truth([folder / "corres" / f"{src_name}.vts", folder / "corres" / f"{tgt_name}.vts"], S, T)
    gs, gt = S.file_to_clean[gs], T.file_to_clean[gt]
    t0 = time.perf_counter()
    geo.solver_for(S)
    factor = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    maps = [rng.integers(0, S.n_vertices, T.n_vertices) for _ in range(n_maps)]
    new_distances = HeatGeodesics.distances
    rows: list[dict] = []
    for i, p2p in enumerate(maps):
        HeatGeodesics.distances = old_distances
        t0 = time.perf_counter()
        old = geo.map_errors_per_map(S, gs, gt, p2p)
        t_old = time.perf_counter() - t0
        HeatGeodesics.distances = new_distances
        t0 = time.perf_counter()
        new = geo.map_errors(S, gs, gt, p2p)
        t_new = time.perf_counter() - t0
        same = bool(np.array_equal(old, new, equal_nan=True))
        diff = float(np.nanmax(np.abs(old - new) / np.maximum(np.abs(old), 1e-300)))
        rows.append({"map": i, "old_s": t_old, "new_s": t_new, "bit_identical": same, "max_rel_diff": diff})
        print(f"map {i}: old {t_old:.3f} s, new {t_new:.3f} s, bit-identical {same}, max rel diff {diff:.2e}",
              flush=True)
    # the first map's fill alone, new distances against old (same chunks): the masked-write saving
    table = geo.GroundTruthDistances(S, gs)
    part = table.sources[:1024]
    times = {}
    for name, fn in (("old", old_distances), ("new", new_distances), ("old2", old_distances), ("new2", new_distances)):
        t0 = time.perf_counter()
        for a in range(0, len(part), 64):
            fn(geo.solver_for(S), part[a:a + 64])
        times[name] = time.perf_counter() - t0
    old_total, new_total = sum(r["old_s"] for r in rows), sum(r["new_s"] for r in rows)
    summary = {
        "pair": [src_name, tgt_name], "threads": threads, "rows": len(gs), "distinct_sources": len(table.sources),
        "n_source": S.n_vertices, "table_MB": table.table.nbytes / 1e6, "factor_s": factor, "maps": rows,
        "ratio_old_over_new": old_total / new_total,
        "distances_1024_sources_s": times,
    }
    print(f"{n_maps} maps: old {old_total:.2f} s, new {new_total:.2f} s, ratio {old_total / new_total:.1f}; "
          f"1024 sources, old/new distances: {times}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "evaluation_speed.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
