"""Issue 16: which test pairs does the WKS band term change? The search alone, no refiners.

Runs the default initialiser (``fmap``, ``search=auto``: the search without landmarks) on every
FAUST_r test pair (auto_bench_test.test_pairs order) and compares the selected candidate with the
one recorded in the test benchmark's files (``auto_test190*.jsonl``, measured before the band term).
A pair whose selection and fitted map are unchanged keeps its refined results (the refiners get the
same ``C0``); the pairs whose selection changed are re-run with the refiners by
``auto_bench_test.py --configs search --only ...``. One JSON line per pair; resumable.

    python benchmarks/auto_wks_screen.py OUT.jsonl [--weight W]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from auto_bench_test import test_pairs

from corrkit import hypotheses
from corrkit.datasets import load_dataset
from corrkit.pipeline import initial_map
from corrkit.registry import registry
from corrkit.threads import blas_threads, set_thread_budget

RESULTS = Path(__file__).resolve().parent / "results"


def recorded_selection() -> dict[tuple[int, int], str]:
    """The selected label of every test pair in the records before the band term."""
    out = {}
    for path in sorted(RESULTS.glob("auto_test190*.jsonl")):
        if "wks" in path.name:
            continue
        for line in path.read_text().splitlines():
            if line:
                r = json.loads(line)
                out[tuple(r["pair"])] = r["settings"]["search"]["search"]["label"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--weight", type=float, default=None, help="WKS_BAND_WEIGHT (default: the product's)")
    args = ap.parse_args()
    if args.weight is not None:
        hypotheses.WKS_BAND_WEIGHT = args.weight
    set_thread_budget(1)
    data = load_dataset("faust_r")
    before = recorded_selection()
    ivals = registry().get("initialiser", "fmap").resolve({})
    out_path = Path(args.out)
    done = set()
    if out_path.exists():
        done = {tuple(json.loads(x)["pair"]) for x in out_path.read_text().splitlines() if x}
    with open(out_path, "a") as out:
        for n, (i, j) in enumerate(test_pairs(), 1):
            if (i, j) in done:
                continue
            t0 = time.perf_counter()
            source, target = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
            with blas_threads(1):
                init = initial_map(source, target, None, "fmap", ivals)
            s = init.info["search"]
            rec = {"pair": [i, j], "weight": hypotheses.WKS_BAND_WEIGHT, "label": s["label"],
                   "before": before.get((i, j)), "changed": s["label"] != before.get((i, j)),
                   "C0_norm": float(np.linalg.norm(init.C)), "timings": s["timings"], "candidates": s["candidates"]}
            out.write(json.dumps(rec) + "\n")
            out.flush()
            print(f"[{n}/190] {i}-{j} {rec['before']} -> {rec['label']}{' CHANGED' if rec['changed'] else ''} "
                  f"({time.perf_counter() - t0:.1f}s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
