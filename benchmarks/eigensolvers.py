"""Eigensolver comparison: the k smallest Laplace-Beltrami eigenpairs by shift-invert Lanczos (ARPACK
through ``scipy.sparse.linalg.eigsh``) with three factorisations of ``W - sigma A``:

- ``superlu``: scipy's default inside ``eigsh(sigma=...)`` (SuperLU, COLAMD ordering, pivoting);
- ``superlu-sym``: SuperLU with a symmetric ordering and no pivoting (as corrkit.evaluation uses);
- ``cholespy``: the sparse Cholesky of the ``cholespy`` package (corrkit's default when installed).

Same meshes (FAUST_r tr_reg_080 and remeshed copies of tr_reg_081 from benchmarks/scale.py), same
start vector, k = 100 and 200, BLAS threads fixed with threadpoolctl (``--threads``, default 1: the
2 cores here are shared with other engineers' jobs, and oversubscribed BLAS threads made ARPACK 3-4x
slower in a first measurement). Each cell is the best of ``--repeat`` runs; the ratio is against
``superlu`` measured in the same process. Agreement is checked (largest relative eigenvalue gap).

    python benchmarks/eigensolvers.py --sizes 5000,20000,50000 --k 100,200
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as sla

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

METHODS = ("superlu", "superlu-sym", "cholespy")


def solve(W, A, k: int, method: str) -> tuple[np.ndarray, float, float]:
    """``(evals, factor seconds, total seconds)`` of one shift-invert solve by ``method``."""
    from corrkit.spectral import _cholespy_inverse

    n = W.shape[0]
    mass = A.diagonal()
    sigma = -1e-6 * max(float(np.median(W.diagonal() / mass)), 1e-12)
    v0 = np.ones(n) + 1e-3 * np.cos(np.arange(n))
    Wc, Ac = W.tocsc(), A.tocsc()
    t0 = time.perf_counter()
    if method == "superlu":
        opinv = None
    elif method == "superlu-sym":
        lu = sla.splu((Wc - sigma * Ac).tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
        opinv = sla.LinearOperator((n, n), matvec=lu.solve, dtype=np.float64)
    elif method == "cholespy":
        opinv = _cholespy_inverse(Wc - sigma * Ac)
    else:
        raise ValueError(method)
    t1 = time.perf_counter()
    evals = sla.eigsh(Wc, k=k, M=Ac, sigma=sigma, which="LM", v0=v0, OPinv=opinv)[0]
    t2 = time.perf_counter()
    # superlu factorises inside eigsh: its factor time is not separable
    return np.sort(evals), (t1 - t0) if opinv is not None else float("nan"), t2 - t0


def operator_cost(W, A, method: str, solves: int = 20) -> tuple[float, float]:
    """``(factor seconds, seconds per solve)`` of the shift-invert operator alone (median of ``solves``).

    ARPACK's own work is the same for every method (same start vector, same operator up to rounding),
    so these two numbers are what the methods really differ in; the full solve time is noisier.
    """
    from corrkit.spectral import _cholespy_inverse

    n = W.shape[0]
    sigma = -1e-6 * max(float(np.median(W.diagonal() / A.diagonal())), 1e-12)
    M = (W.tocsc() - sigma * A.tocsc()).tocsc()
    t0 = time.perf_counter()
    if method == "superlu":
        apply = sla.splu(M).solve  # what eigsh(sigma=...) builds internally
    elif method == "superlu-sym":
        apply = sla.splu(M, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve
    else:
        apply = _cholespy_inverse(M).matvec
    factor = time.perf_counter() - t0
    b = np.random.default_rng(0).standard_normal(n)
    times = []
    for _ in range(solves):
        t = time.perf_counter()
        apply(b)
        times.append(time.perf_counter() - t)
    return factor, float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print a Markdown table."""
    from scale import TARGET_SHAPE, remeshed
    from threadpoolctl import threadpool_limits

    from corrkit.datasets import resolve_dataset
    from corrkit.shape import Shape

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="5000,20000,50000,150000",
                    help="5000 is the FAUST_r shape itself; others are remeshed copies")
    ap.add_argument("--k", default="100,200")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--max-superlu", type=int, default=10**9,
                    help="skip the superlu methods above this many vertices (they may take minutes)")
    args = ap.parse_args(argv)
    data = resolve_dataset("faust_r")
    methods = args.methods.split(",")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared); BLAS threads {args.threads}")
    print("| n | k | " + " | ".join(f"{m} s" for m in methods) + " | superlu / cholespy | max rel eigenvalue gap |")
    print("|---|---|" + "---|" * len(methods) + "---|---|")
    cost_rows = []
    with threadpool_limits(args.threads):
        for n in [int(s) for s in args.sizes.split(",")]:
            path = data / "tr_reg_080.off" if n == 5000 else remeshed(data / f"{TARGET_SHAPE}.off", n)
            shape = Shape.load(path)
            W, A = shape.laplacian
            skip = shape.n_vertices > args.max_superlu
            cost_rows.append((shape.n_vertices, {m: operator_cost(W, A, m) for m in methods
                                                 if not (m.startswith("superlu") and skip)}))
            for k in [int(s) for s in args.k.split(",")]:
                runs, evals = {}, {}
                use = [m for m in methods if not (m.startswith("superlu") and shape.n_vertices > args.max_superlu)]
                for _ in range(args.repeat):  # interleaved, so that a burst of load hits every method
                    for m in use:
                        ev, _, total = solve(W, A, k, m)
                        runs.setdefault(m, []).append(total)
                        evals[m] = ev
                times = {m: float(np.median(v)) for m, v in runs.items()}
                ref = evals.get("superlu", next(iter(evals.values())))
                gap = max(float(np.max(np.abs(e[1:] - ref[1:]) / ref[1:])) for e in evals.values())
                ratio = times["superlu"] / times["cholespy"] if "superlu" in times and "cholespy" in times else np.nan
                cells = " | ".join(f"{times[m]:.2f}" if m in times else "-" for m in methods)
                print(f"| {shape.n_vertices} | {k} | {cells} | {ratio:.2f} | {gap:.1e} |", flush=True)
    print("\nShift-invert operator alone: factorisation seconds / milliseconds per solve")
    print("| n | " + " | ".join(methods) + " |")
    print("|---|" + "---|" * len(methods))
    for n, cost in cost_rows:
        print(f"| {n} | " + " | ".join(f"{cost[m][0]:.2f} / {1e3 * cost[m][1]:.1f}" if m in cost else "-"
                                        for m in methods) + " |")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
