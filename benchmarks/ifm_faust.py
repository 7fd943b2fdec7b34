"""IFM vs the baselines on the FAUST_r test pairs, all from identical initial maps (run by hand).

Usage::

    python benchmarks/ifm_faust.py run OUT.jsonl [--setting landmarks|auto] [--pairs 80-81,...]
    python benchmarks/ifm_faust.py report OUT.jsonl [--md docs/x.md] [--png docs/x]

``run`` appends one JSON line per (pair, method): mean/median error, AUC, Dirichlet smoothness,
coverage, refinement seconds, the CQC curve and (for the full-resolution iterative methods) the
mean error after every step. Default pairs: the 45 pairs i < j of shapes 80-89 (source i). The
parameters are fixed in ``METHODS`` and were chosen on training shapes 0-79 only (see
``benchmarks/ifm_tune.py``). ``report`` prints a markdown table (ratios against ZoomOut from the
same initial maps), and writes the CQC plot and the mean-error-per-iteration plot (paper Fig. 1).
BLAS threads: ``CORRKIT_BENCH_THREADS`` (default 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from ifm_common import ROOT, Evaluator, initial, load_shape, recorded_keys, run_refiner, test_pairs_80_89  # noqa: E402
from ifm_tune import limit_threads  # noqa: E402

# Chosen on training pairs (benchmarks/ifm_tune.py); the paper's defaults otherwise.
IFM = {"k_step": 5, "k_max": 100, "sinkhorn_eps": 0.01, "smooth_steps": 0}  # the paper's method alone
SMOOTH = {"smooth_steps": 5, "smooth_weight": 30.0, "smooth_time": 2.0}
METHODS: dict[str, tuple[str, dict, bool]] = {  # label: (refiner, params, record per-step errors)
    "NN": ("nn", {}, False),
    "ICP": ("icp", {}, False),
    "ZoomOut": ("zoomout", {}, True),
    "ZoomOut*": ("zoomout", {"samples": 500}, False),
    "MWP": ("mwp", {}, True),
    "IFM": ("ifm", IFM, True),
    "IFM (Eq. 11 direction)": ("ifm", {**IFM, "direction": "pushforward"}, False),
    "IFM*": ("ifm", {**IFM, "samples": 500}, False),
    "IFM + smooth": ("ifm", {**IFM, **SMOOTH}, False),
    "ZoomOut + smooth": ("ifm", {"k_step": 1, "filter": "off", "pointwise": "nn", **SMOOTH}, False),
}
CQC_T = np.linspace(0.0, 0.25, 101)


def frozen_initial(i: int, j: int, setting: str):
    """The pair's initial map, frozen on first use (a later change to the initialiser leaves it as it was).

    Stored beside ``initial``'s cache under ``faust_<setting>/``, so methods added later to a run
    start from exactly the same map as the earlier ones.
    """
    import os

    from corrkit.maps import InitialMap

    path = Path(os.environ.get("CORRKIT_BENCH_CACHE", "/tmp/corrkit_bench")) / f"faust_{setting}" / f"{i}_{j}.npz"
    if path.is_file():
        z = np.load(path)
        return InitialMap(C=z["C"], p2p=z["p2p"])
    init = initial(i, j, use_landmarks=setting == "landmarks")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, C=init.C, p2p=init.p2p)
    return init


def run(out: str, setting: str, pairs: list[tuple[int, int]], methods: list[str]) -> None:
    from corrkit.evaluation import cqc_curve
    from corrkit.threads import blas_threads

    limit_threads()
    import os

    n = int(os.environ.get("CORRKIT_BENCH_THREADS", "1"))
    done = recorded_keys(out, lambda r: (r["pair"][0], r["pair"][1], r["method"]))
    ev = Evaluator()
    for i, j in pairs:
        todo = [m for m in ["Ini", *methods] if (i, j, m) not in done]
        if not todo:
            continue
        M, N = load_shape(i), load_shape(j)
        with blas_threads(None):
            M.eigenbasis(100)
            N.eigenbasis(100)
        init = frozen_initial(i, j, setting)
        for label in todo:
            per_step = None
            if label == "Ini":
                p2p, sec = init.p2p, 0.0
            else:
                name, params, record = METHODS[label]
                with blas_threads(n):
                    st, sec, states = run_refiner(name, M, N, init, params, keep=record)
                p2p = st.p2p
                if record:
                    per_step = [[int(s.k), float(ev.errors(s.p2p, i, j).mean())] for s in states]
            err = ev.errors(p2p, i, j)
            r = {"pair": [i, j], "method": label, "setting": setting, **ev(p2p, i, j), "seconds": sec,
                 "cqc": cqc_curve(err, CQC_T)[1].round(5).tolist(), "per_step": per_step}
            with open(out, "a") as fh:
                fh.write(json.dumps(r) + "\n")
            print(i, j, label, f"{r['mean']:.4f} smooth {r['smooth']:.3f} cov {r['coverage']:.3f} {sec:.2f}s",
                  flush=True)


def report(path: str, md: str | None, png: str | None, baseline: str = "ZoomOut") -> str:
    rows = [json.loads(line) for line in open(path)]
    by: dict[str, dict[tuple, dict]] = {}
    for r in rows:
        by.setdefault(r["method"], {})[tuple(r["pair"])] = r
    base = by[baseline]
    order = ["Ini", *[m for m in METHODS if m in by]]
    lines = [
        "| method | pairs | mean err | ratio vs ZoomOut | median err | pairs > 0.05 | AUC | Dirichlet | coverage "
        "| median s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in order:
        d = by[m]
        common = [p for p in d if p in base]
        mean = np.mean([d[p]["mean"] for p in common])
        ratio = mean / np.mean([base[p]["mean"] for p in common])
        lines.append(
            f"| {m} | {len(common)} | {mean:.4f} | {ratio:.3f} | {np.mean([d[p]['median'] for p in common]):.4f} | "
            f"{sum(d[p]['mean'] > 0.05 for p in common)} | {np.mean([d[p]['auc'] for p in common]):.3f} | "
            f"{np.mean([d[p]['smooth'] for p in common]):.3f} | {np.mean([d[p]['coverage'] for p in common]):.3f} | "
            f"{np.median([d[p]['seconds'] for p in common]):.2f} |"
        )
    table = "\n".join(lines)
    print(table)
    if md:
        Path(md).write_text(table + "\n")
    if png:
        from matplotlib import colormaps
        from matplotlib.figure import Figure

        colours = dict(zip(order, colormaps["tab20"](np.linspace(0, 1, len(order))), strict=True))
        styles = {m: "--" if ("*" in m or "+" in m or "Eq. 11" in m) else "-" for m in order}
        fig = Figure(figsize=(6, 4.5))
        ax = fig.subplots()
        for m in order:
            curves = np.array([r["cqc"] for r in by[m].values()])
            ax.plot(CQC_T, curves.mean(0), label=m, lw=1.3, color=colours[m], ls=styles[m])
        ax.set_xlabel("geodesic error (units of sqrt(area))")
        ax.set_ylabel("fraction of correspondences")
        ax.set_xlim(0, 0.08)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(f"{png}_cqc.png", dpi=120)
        fig = Figure(figsize=(6, 4.5))
        ax = fig.subplots()
        for m in order:
            steps = [r["per_step"] for r in by[m].values() if r.get("per_step")]
            if not steps:
                continue
            L = max(len(s) for s in steps)  # runs that stopped early (MWP) keep their last error
            arr = np.array([[e for _, e in s] + [s[-1][1]] * (L - len(s)) for s in steps])
            longest = max(steps, key=len)
            ax.plot(np.arange(L), arr.mean(0), marker=".", color=colours[m], ls=styles[m],
                    label=f"{m} (k: {longest[0][0]}..{longest[-1][0]})")
        ax.set_xlabel("iteration")
        ax.set_ylabel("mean geodesic error")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(f"{png}_iterations.png", dpi=120)
    return table


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cmd", choices=("run", "report"))
    ap.add_argument("out")
    ap.add_argument("--setting", default="landmarks", choices=("landmarks", "auto"))
    ap.add_argument("--pairs", default="")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--reverse", action="store_true", help="visit the pairs in reverse order")
    ap.add_argument("--md", default=None)
    ap.add_argument("--png", default=str(ROOT / "docs" / "ifm_faust"))
    args = ap.parse_args()
    if args.cmd == "run":
        pairs = ([tuple(int(x) for x in p.split("-")) for p in args.pairs.split(",")] if args.pairs
                 else test_pairs_80_89())
        if args.reverse:
            pairs = pairs[::-1]
        run(args.out, args.setting, pairs, [m for m in args.methods.split(",") if m])
    else:
        report(args.out, args.md, args.png)


if __name__ == "__main__":
    main()
