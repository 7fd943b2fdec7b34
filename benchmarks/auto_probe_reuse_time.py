"""Issue 16, round 11: what reusing the confidence probe's IFM* run saves in ``corrkit match --refiner ifm``.

The search's confidence probe refines its winner by IFM* (``ifm:samples=500``); when the match's
refiner is that same IFM*, :func:`corrkit.pipeline.run_match` now reuses the probe's final state
instead of running it again (:func:`corrkit.pipeline.take_final_state`). This times ``run_match`` on one
5k pair (FAUST_r 4-15, one thread) with the reuse and without it (an ``on_step`` callback turns it
off, as in the app), alternating, and checks that both give the same map.

    python benchmarks/auto_probe_reuse_time.py [--repeats 3] [--pair 4 15]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from corrkit.datasets import load_dataset
from corrkit.pipeline import run_match


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pair", type=int, nargs=2, default=(4, 15))
    args = ap.parse_args()
    data = load_dataset("faust_r")
    i, j = args.pair
    M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
    run_match(M, N, None, "fmap", {}, "ifm", {"samples": 500}, threads=1)  # warm: Laplacians, eigenpairs, descriptors
    rows: dict[str, list[tuple[float, float, float]]] = {"reused": [], "not reused": []}
    maps = {}
    for _ in range(args.repeats):
        for label, on_step in (("reused", None), ("not reused", lambda s: None)):
            c, w = time.process_time(), time.perf_counter()
            r = run_match(M, N, None, "fmap", {}, "ifm", {"samples": 500}, on_step=on_step, threads=1)
            rows[label].append((time.process_time() - c, time.perf_counter() - w, r.timings["refinement"]))
            assert ("reused" in r.final.info) == (on_step is None)
            maps[label] = r.p2p
    assert np.array_equal(maps["reused"], maps["not reused"])
    print(f"pair {i}-{j}, {M.n_vertices}/{N.n_vertices} vertices, load {os.getloadavg()[0]:.1f}, "
          f"{args.repeats} repeats; the maps are identical")
    for label, x in rows.items():
        a = np.median(np.array(x), axis=0)
        print(f"{label:>10}: CPU {a[0]:.2f} s, wall {a[1]:.2f} s, refinement stage {a[2]:.3f} s (medians)")


if __name__ == "__main__":
    main()
