"""Refinement time of IFM* against ZoomOut* (both 500 samples) in the same process (run by hand).

Usage: ``python benchmarks/ifm_speed.py [n_pairs] [threads] [repeats]`` (default 10 1 3). Uses the
frozen 5-landmark initial maps of the FAUST_r test benchmark (``ifm_faust.py``), eigenbases already
cached; methods are interleaved per pair and repeated, so machine load affects both alike. Prints the median seconds
and the ratio IFM*/ZoomOut*. Timings include farthest-point sampling and the dense recovery.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from ifm_common import RESULTS, load_shape, run_refiner, test_pairs_80_89  # noqa: E402
from ifm_faust import IFM, frozen_initial  # noqa: E402

VARIANTS = {
    "ZoomOut*": ("zoomout", {"samples": 500}),
    "IFM* (default: 2 smooth steps)": ("ifm", {"samples": 500}),
    "IFM* (3 smooth steps)": ("ifm", {"samples": 500, "smooth_steps": 3}),
    "IFM* (paper: smooth_steps=0)": ("ifm", {**IFM, "samples": 500}),
}


def machine_gflops(seconds: float = 1.0) -> float:
    """Single-thread float32 GEMM speed now (1000^3), a gauge of how fast this shared machine runs."""
    from corrkit.threads import blas_threads

    A = np.random.default_rng(0).normal(size=(1000, 1000)).astype(np.float32)
    with blas_threads(1):
        A @ A
        count, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            A @ A
            count += 1
    return 2e9 * count / (time.perf_counter() - t0) / 1e9


def main(n_pairs: int = 10, threads: int = 1, repeats: int = 3) -> None:
    """Median refinement seconds per variant over ``n_pairs`` test pairs x ``repeats``, within ``threads``."""
    import os

    from corrkit.allocator import tune_allocator
    from corrkit.threads import blas_threads, set_thread_budget

    tune_allocator()  # as the CLI does
    set_thread_budget(threads)
    gauge = [machine_gflops()]
    times: dict[str, list[float]] = {k: [] for k in VARIANTS}
    for i, j in test_pairs_80_89()[:n_pairs]:
        M, N = load_shape(i), load_shape(j)
        M.eigenbasis(100)
        N.eigenbasis(100)
        init = frozen_initial(i, j, "landmarks")
        for _ in range(repeats):
            for label, (name, params) in VARIANTS.items():
                with blas_threads(1):  # as corrkit match: large products raise it within the budget
                    _, sec, _ = run_refiner(name, M, N, init, params)
                times[label].append(sec)
    gauge.append(machine_gflops())
    base = np.median(times["ZoomOut*"])
    out = {k: {"median_s": float(np.median(v)), "ratio_vs_zoomout*": float(np.median(v) / base)}
           for k, v in times.items()}
    out["meta"] = {"pairs": n_pairs, "threads": threads, "repeats": repeats, "load": os.getloadavg(),
                   "gemm_gflops_1thread_before_after": gauge}
    print(json.dumps(out, indent=1))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"ifm_speed_t{threads}.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    t0 = time.time()
    main(*(int(a) for a in sys.argv[1:]))
    print(f"{time.time() - t0:.0f}s")
