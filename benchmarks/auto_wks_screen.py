"""Issue 16: which test pairs does the WKS band term change? The search alone, no refiners.

Runs the default initialiser (``fmap``, ``search=auto``: the search without landmarks) on every
FAUST_r test pair (auto_bench_test.test_pairs order) and compares the selected candidate with the
one recorded in the test benchmark's files (``auto_test190*.jsonl``, measured before the band term).
A pair whose selection and fitted map are unchanged keeps its refined results (the refiners get the
same ``C0``); the pairs whose selection changed are re-run with the refiners by
``auto_bench_test.py --configs search --only ...``. One JSON line per pair; resumable.

    python benchmarks/auto_wks_screen.py OUT.jsonl [--weight W]
    python benchmarks/auto_wks_screen.py --merge SEARCH_ONLY.jsonl MERGED.jsonl

``--merge`` writes full test records for auto_report.py: each pair's ``off`` block from the records
before the band term (``search=off`` does not run the search, so it is unchanged) and its ``search``
block from the ``--configs search`` run of auto_bench_test.py with the band term.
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


def merge(search_only: Path, merged: Path) -> None:
    """Full records: the old ``off`` blocks with the new ``search`` blocks (pairs in ``search_only`` only)."""
    old = {}
    for path in sorted(RESULTS.glob("auto_test190*.jsonl")):
        for line in path.read_text().splitlines():
            if line:
                r = json.loads(line)
                old.setdefault(tuple(r["pair"]), r)
    merged.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with open(merged, "w") as out:
        for line in search_only.read_text().splitlines():
            if not line:
                continue
            r = json.loads(line)
            base = old[tuple(r["pair"])]
            rec = {"pair": r["pair"], "cross": r["cross"],
                   "settings": {"off": base["settings"]["off"], "search": r["settings"]["search"]}}
            out.write(json.dumps(rec) + "\n")
            n += 1
    print(f"{n} pairs -> {merged}", file=sys.stderr)


def main() -> None:
    if sys.argv[1:2] == ["--merge"]:
        merge(Path(sys.argv[2]), Path(sys.argv[3]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--weight", type=float, default=None, help="WKS_BAND_TOLERANCE (default: the product's)")
    args = ap.parse_args()
    if args.weight is not None:
        hypotheses.WKS_BAND_TOLERANCE = args.weight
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
            rec = {"pair": [i, j], "tolerance": hypotheses.WKS_BAND_TOLERANCE, "label": s["label"],
                   "before": before.get((i, j)), "changed": s["label"] != before.get((i, j)),
                   "C0_norm": float(np.linalg.norm(init.C)), "timings": s["timings"], "candidates": s["candidates"]}
            out.write(json.dumps(rec) + "\n")
            out.flush()
            print(f"[{n}/190] {i}-{j} {rec['before']} -> {rec['label']}{' CHANGED' if rec['changed'] else ''} "
                  f"({time.perf_counter() - t0:.1f}s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
