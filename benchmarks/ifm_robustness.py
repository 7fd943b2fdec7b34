"""The paper's Fig. 3 on our data: IFM vs ZoomOut from noisy 10x10 initial maps (run by hand).

One FAUST_r pair; a 10x10 initial map from the ``fmap`` initialiser (5 landmarks); 100 independent
draws of white Gaussian noise ``sigma * N(0, 1)`` added to it; each refined by IFM and by ZoomOut
with k_step 10 up to k_max 100. Writes the per-iteration mean error plot to
``docs/ifm_fig3_robustness.png`` and the numbers to ``benchmarks/results/ifm_fig3_robustness.json``. A run
*converges* if its final error is below 2x the error the same method reaches from the clean map.

Usage: ``python benchmarks/ifm_robustness.py [source target] [--draws 100] [--sigma 0.2]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from ifm_common import RESULTS, ROOT, Evaluator, initial, load_shape  # noqa: E402
from ifm_tune import limit_threads  # noqa: E402


def curve(name: str, M, N, C: np.ndarray, params: dict, ev: Evaluator, i: int, j: int) -> list[float]:
    from corrkit.maps import InitialMap
    from corrkit.pipeline import refine

    return [float(ev.errors(st.p2p, i, j).mean()) for st in refine(M, N, InitialMap(C=C), name, params)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("pair", nargs="*", type=int, default=[0, 23])
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--sigma", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ifm", default="{}", help="extra IFM parameters as JSON")
    ap.add_argument("--out", default=str(ROOT / "docs" / "ifm_fig3_robustness.png"), help="the plot")
    ap.add_argument("--json", default=str(RESULTS / "ifm_fig3_robustness.json"), help="the numbers")
    args = ap.parse_args()
    limit_threads()
    from corrkit.threads import blas_threads

    i, j = args.pair
    M, N = load_shape(i), load_shape(j)
    M.eigenbasis(100)
    N.eigenbasis(100)
    init = initial(i, j, params={"k": 10})
    ev = Evaluator()
    methods = {
        "IFM": ("ifm", {"k_step": 10, "k_max": 100, **json.loads(args.ifm)}),
        "ZoomOut": ("zoomout", {"k_step": 10, "k_max": 100}),
    }
    rng = np.random.default_rng(args.seed)
    noises = [args.sigma * rng.normal(size=init.C.shape) for _ in range(args.draws)]
    res: dict[str, dict] = {}
    t0 = time.time()
    with blas_threads(1):
        for label, (name, params) in methods.items():
            clean = curve(name, M, N, init.C, params, ev, i, j)
            runs = []
            for d, noise in enumerate(noises):
                runs.append(curve(name, M, N, init.C + noise, params, ev, i, j))
                if d % 10 == 0:
                    print(label, d, f"{runs[-1][-1]:.4f}", f"{time.time() - t0:.0f}s", flush=True)
            arr = np.array(runs)
            finals = arr[:, -1]
            res[label] = {
                "clean": clean, "runs": arr.tolist(), "mean_curve": arr.mean(0).tolist(),
                "converged": float(np.mean(finals < 2 * clean[-1])), "final_mean": float(finals.mean()),
                "final_median": float(np.median(finals)), "params": params,
            }
    meta = {"pair": [i, j], "sigma": args.sigma, "draws": args.draws, "seed": args.seed,
            "init_k": int(init.C.shape[0]), "init_error": float(ev.errors(init.p2p, i, j).mean())}
    out, raw = Path(args.out), Path(args.json)
    for folder in (out.parent, raw.parent):
        folder.mkdir(parents=True, exist_ok=True)
    raw.write_text(json.dumps({"meta": meta, **res}))

    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (label, r) in zip(axes, res.items(), strict=True):
        arr = np.array(r["runs"])
        x = np.arange(arr.shape[1])
        for row in arr:
            ax.plot(x, row, color="0.7", lw=0.6, ls=":")
        ax.plot(x, arr.mean(0), color="red", lw=2, label="mean of noisy runs")
        ax.plot(x, r["clean"], color="black", lw=1.2, ls="--", label="clean 10x10 init")
        ax.set_title(f"{label}: {100 * r['converged']:.0f}% converge (< 2x clean)")
        ax.set_xlabel("iteration (k = 10, 20, ..., 100)")
        ax.set_yscale("log")
        ax.legend()
    axes[0].set_ylabel("mean geodesic error (units of sqrt(area))")
    fig.suptitle(f"FAUST_r {i}->{j}: {args.draws} draws of white noise sigma={args.sigma} on a 10x10 map")
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=110)
    print(json.dumps({k: {kk: v[kk] for kk in ("converged", "final_mean", "final_median")} for k, v in res.items()}))
    print("clean", {k: v["clean"][-1] for k, v in res.items()}, meta)


if __name__ == "__main__":
    main()
