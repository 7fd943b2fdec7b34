"""Parameter study of IFM on FAUST_r *training* pairs (shapes 0-79 only), run by hand.

Usage: ``python benchmarks/ifm_tune.py OUT.jsonl CONFIG_SET [pairs]`` where CONFIG_SET names a
list in ``CONFIGS`` below. Every (pair, config) result is appended as one JSON line (mean/median
error, AUC, Dirichlet smoothness, coverage, refinement seconds), so runs can be resumed and
summarised with ``python benchmarks/ifm_tune.py --summary OUT.jsonl``. All methods of a pair start
from the same (cached) 5-landmark initial map. BLAS threads: ``CORRKIT_BENCH_THREADS`` (default 1).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from ifm_common import Evaluator, initial, load_shape, recorded_keys, run_refiner  # noqa: E402

# Training pairs (source, target): four sources with cached geodesics, same and other subjects.
TRAIN_PAIRS = [(0, 5), (0, 23), (0, 71), (13, 17), (13, 34), (13, 62), (26, 21), (26, 48), (26, 77),
               (47, 42), (47, 3), (47, 55)]

BASE: dict = {}
SMOOTH = {"smooth_steps": 5, "smooth_weight": 30.0, "smooth_time": 2.0}
# Each set studies one question; ``{}`` means the current defaults. The labels are those of the
# results in benchmarks/results/ifm_tuning_train.jsonl, ifm_session2_train.jsonl and ifm_session3_train.jsonl.
CONFIGS: dict[str, list[tuple[str, str, dict]]] = {
    # The baselines and IFM's ablations: direction, pointwise solver, filter placement, sampling.
    "methods": [
        ("zoomout", "zoomout", {}),
        ("zoomout5", "zoomout", {"k_step": 5}),
        ("ifm", "ifm", {}),
        ("ifm_push", "ifm", {"direction": "pushforward"}),
        ("ifm_nn", "ifm", {"pointwise": "nn"}),
        ("ifm_push_nn", "ifm", {"pointwise": "nn", "direction": "pushforward"}),
        ("ifm_nofilter", "ifm", {"filter": "off"}),
        ("ifm_fmapfilter", "ifm", {"filter": "fmap"}),
        ("ifm_s500", "ifm", {"samples": 500}),
        ("zoomout_s500", "zoomout", {"samples": 500}),
        ("mwp", "mwp", {}),
    ],
    # The Sinkhorn filter's regularisation and iterations, and the basis growth.
    "sinkhorn": [
        ("ifm_e01", "ifm", {"sinkhorn_eps": 0.01}),
        ("ifm_e03", "ifm", {"sinkhorn_eps": 0.03}),
        ("ifm_fmap_e01", "ifm", {"sinkhorn_eps": 0.01, "filter": "fmap"}),
        ("ifm_fmap_e03", "ifm", {"sinkhorn_eps": 0.03, "filter": "fmap"}),
        ("ifm_e01_it50", "ifm", {"sinkhorn_eps": 0.01, "sinkhorn_iters": 50}),
        ("ifm_e01_step1", "ifm", {"sinkhorn_eps": 0.01, "k_step": 1}),
        ("ifm_e01_s500", "ifm", {"sinkhorn_eps": 0.01, "samples": 500}),
    ],
    # Dirichlet-aware smooth steps after Algorithm 1.
    "smooth": [
        ("ifm_e01", "ifm", {"sinkhorn_eps": 0.01}),
        ("ifm_e01_smooth", "ifm", {"sinkhorn_eps": 0.01, **SMOOTH}),
    ],
    # Full-resolution steps after the accelerated variant's dense recovery.
    "sampled_smooth": [
        ("zoomout", "zoomout", {}),
        ("ifm_s500", "ifm", {"samples": 500}),
        ("ifm_s500_dense1", "ifm", {"samples": 500, "smooth_steps": 1, "smooth_weight": 0.0}),
        ("ifm_s500_sm1", "ifm", {"samples": 500, **SMOOTH, "smooth_steps": 1}),
        ("ifm_s500_sm2", "ifm", {"samples": 500, **SMOOTH, "smooth_steps": 2}),
        ("ifm_s1000", "ifm", {"samples": 1000}),
    ],
    # Local candidate search in the smooth steps (smooth_candidates), full and accelerated.
    "candidates": [
        ("ifm_e01_smooth", "ifm", {**SMOOTH}),
        ("ifm_smooth_c32", "ifm", {**SMOOTH, "smooth_candidates": 32}),
        ("ifm_smooth_c64", "ifm", {**SMOOTH, "smooth_candidates": 64}),
        ("ifm_s500_sm1_c64", "ifm", {"samples": 500, **SMOOTH, "smooth_steps": 1, "smooth_candidates": 64}),
        ("ifm_s500_sm2_c64", "ifm", {"samples": 500, **SMOOTH, "smooth_steps": 2, "smooth_candidates": 64}),
        ("ifm_s500_sm5_c64", "ifm", {"samples": 500, **SMOOTH, "smooth_candidates": 64}),
        ("ifm_sm3_c32", "ifm", {**SMOOTH, "smooth_steps": 3, "smooth_candidates": 32}),
    ],
    # The accelerated variant (dense recovery by nearest neighbour, then local Sinkhorn smooth steps):
    # how much each smooth step, the candidate count and the weight are worth, for the speed budget.
    "sampled_steps": [
        ("zoomout", "zoomout", {}),
        ("ifm", "ifm", {}),
        ("ifm_s500_paper", "ifm", {"samples": 500, "smooth_steps": 0}),
        ("ifm_s500_nn_sm1", "ifm", {"samples": 500, "smooth_steps": 1}),
        ("ifm_s500_nn_sm2", "ifm", {"samples": 500, "smooth_steps": 2}),
        ("ifm_s500_nn_sm3_c32", "ifm", {"samples": 500, **SMOOTH, "smooth_steps": 3, "smooth_candidates": 32}),
        ("ifm_s500_c16", "ifm", {"samples": 500, "smooth_candidates": 16}),
        ("ifm_s500_c24", "ifm", {"samples": 500, "smooth_candidates": 24}),
        ("ifm_s500_nn_sm2_c48", "ifm", {"samples": 500, "smooth_steps": 2, "smooth_candidates": 48}),
        ("ifm_s500_nn_sm2_w45", "ifm", {"samples": 500, "smooth_steps": 2, "smooth_weight": 45.0}),
    ],
}


def limit_threads() -> None:
    """Cap every corrkit thread pool at ``CORRKIT_BENCH_THREADS`` (default 1) for this process.

    Also tunes the allocator as the CLI does (:mod:`corrkit.allocator`), so timings compare.
    """
    from corrkit.allocator import tune_allocator
    from corrkit.threads import set_thread_budget

    tune_allocator()
    set_thread_budget(int(os.environ.get("CORRKIT_BENCH_THREADS", "1")))


def main(out: str, config_set: str, pairs_arg: str | None = None) -> None:
    """Run ``config_set`` on the training pairs (``pairs_arg``: ``i-j,i-j``)."""
    from corrkit.threads import blas_threads

    limit_threads()
    configs = CONFIGS[config_set]
    pairs = TRAIN_PAIRS if not pairs_arg else [tuple(int(x) for x in p.split("-")) for p in pairs_arg.split(",")]
    assert all(i < 80 and j < 80 for i, j in pairs), "tuning uses training shapes 0-79 only"
    done = recorded_keys(out, lambda r: (r["pair"][0], r["pair"][1], r["config"]))
    ev = Evaluator()
    n = int(os.environ.get("CORRKIT_BENCH_THREADS", "1"))
    for i, j in pairs:
        M, N = load_shape(i), load_shape(j)
        with blas_threads(None):
            M.eigenbasis(150)
            N.eigenbasis(150)
        init = None
        for label, name, params in configs:
            if (i, j, label) in done:
                continue
            if init is None:
                init = initial(i, j)
                with open(out, "a") as fh:
                    r = {"pair": [i, j], "config": "ini", **ev(init.p2p, i, j), "seconds": 0.0}
                    if (i, j, "ini") not in done:
                        fh.write(json.dumps(r) + "\n")
            with blas_threads(n):
                st, sec, _ = run_refiner(name, M, N, init, {**BASE, **params})
            r = {"pair": [i, j], "config": label, **ev(st.p2p, i, j), "seconds": sec}
            with open(out, "a") as fh:
                fh.write(json.dumps(r) + "\n")
            print(i, j, label, f"{r['mean']:.4f} smooth {r['smooth']:.3f} cov {r['coverage']:.3f} {sec:.2f}s",
                  flush=True)


def summary(path: str, baseline: str = "zoomout") -> None:
    rows = [json.loads(line) for line in open(path)]
    by: dict[str, dict[tuple, dict]] = {}
    for r in rows:
        by.setdefault(r["config"], {})[tuple(r["pair"])] = r
    base = by.get(baseline, {})
    print(f"{'config':22s} {'n':>3s} {'mean':>7s} {'ratio':>6s} {'median':>7s} {'auc':>6s} {'smooth':>7s} "
          f"{'cov':>6s} {'sec(med)':>8s}")
    for cfg, d in by.items():
        common = [p for p in d if p in base]
        mean = np.mean([d[p]["mean"] for p in d])
        ratio = (np.mean([d[p]["mean"] for p in common]) / np.mean([base[p]["mean"] for p in common])
                 if common else float("nan"))
        print(f"{cfg:22s} {len(d):3d} {mean:7.4f} {ratio:6.3f} {np.mean([d[p]['median'] for p in d]):7.4f} "
              f"{np.mean([d[p]['auc'] for p in d]):6.3f} {np.mean([d[p]['smooth'] for p in d]):7.3f} "
              f"{np.mean([d[p]['coverage'] for p in d]):6.3f} {np.median([d[p]['seconds'] for p in d]):8.2f}")


if __name__ == "__main__":
    if sys.argv[1] == "--summary":
        summary(sys.argv[2], *(sys.argv[3:4]))
    else:
        main(*sys.argv[1:])
