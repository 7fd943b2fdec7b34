"""Throughput of ``corrkit batch`` on FAUST_r test shapes 80-89 (45 pairs), IFM* (``ifm``, samples=500).

Runs, in one process, with the disk caches off (every eigenbasis is solved):

- ``shared``: the task graph (each shape's load, Laplacian and eigenbasis once, shared by its 9 pairs),
  with 1 worker and with 2 workers (one thread each);
- ``per-pair``: every pair recomputes its two shapes (``share_shapes=False``), with 2 workers.

It reports pairs per minute (from the first submission to the last map; the cluster's start-up is listed
apart), the speed-up of 2 workers over 1, the speed-up of sharing the per-shape work, and checks that
every configuration wrote byte-identical maps. The geodesic error is off (``evaluate=False``: its
all-pairs geodesics would dominate); the exact-match rate against the ``.vts`` ground truth is printed as
a sanity check. Usage::

    python benchmarks/batch_faust.py [--json benchmarks/results/batch_faust.json] [--pairs N]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

REFINE_PARAMS = {"samples": 500}
SHAPES = "tr_reg_08[0-9].off"


def run_config(collection: str, out: Path, pairs, workers: int, share: bool) -> dict:
    """One batch; returns its figures."""
    from corrkit.batch import match_collection

    t = time.perf_counter()
    summary = match_collection(collection, out, pairs, refine="ifm", refine_params=REFINE_PARAMS,
                               scheduler="processes", workers=workers, threads_per_worker=1, use_cache=False,
                               share_shapes=share, evaluate=False, dashboard=False, progress=False)
    wall = time.perf_counter() - t
    rows = summary["pairs"]
    done = summary["counts"]["done"]
    if done != len(rows):
        raise SystemExit(f"{summary['counts']['failed']} pairs failed: {summary['failures'][:3]}")
    compute = summary["compute_seconds"]
    return {
        "workers": workers, "share_shapes": share, "pairs": done, "compute_seconds": compute, "wall_seconds": wall,
        "startup_seconds": wall - compute, "pairs_per_minute": 60.0 * done / compute,
        "median_pair_seconds": statistics.median(r["timings"]["pair"] for r in rows),
        "median_refinement_seconds": statistics.median(r["timings"]["refinement"] for r in rows),
        "shape_eigenbasis_seconds": statistics.median(
            s["timings"]["eigenbasis"] for s in summary["shapes"] if s.get("timings")),
        "exact_matches": statistics.mean(r["metrics"].get("exact_matches", float("nan")) for r in rows),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", help="faust_r folder (default: $CORRKIT_DATASETS/faust_r)")
    parser.add_argument("--pairs", type=int, help="only the first N of the 45 pairs (a quick check)")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args(argv)

    from corrkit.batch import plan_pairs, read_collection
    from corrkit.datasets import resolve_dataset

    root = Path(args.dataset) if args.dataset else resolve_dataset("faust_r")
    collection = str(root / SHAPES)
    pairs = plan_pairs(read_collection(collection), "all")[: args.pairs or None]
    configs = [("shared, 1 worker", 1, True), ("shared, 2 workers", 2, True), ("per-pair, 2 workers", 2, False)]
    results = {}
    maps = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers, share in configs:
            out = Path(tmp) / label.replace(", ", "_").replace(" ", "_")
            results[label] = run_config(collection, out, pairs, workers, share)
            maps[label] = {p.name: p.read_bytes() for p in sorted(out.glob("*__*.txt"))}
            r = results[label]
            print(f"{label:22s} {r['pairs_per_minute']:6.1f} pairs/min  ({r['pairs']} pairs in "
                  f"{r['compute_seconds']:.1f} s, cluster start {r['startup_seconds']:.1f} s; median pair "
                  f"{r['median_pair_seconds']:.2f} s, refinement {r['median_refinement_seconds']:.2f} s; "
                  f"exact matches {100 * r['exact_matches']:.1f}%)", flush=True)
    first = next(iter(maps.values()))
    identical = all(m == first for m in maps.values())
    two_vs_one = results["shared, 2 workers"]["pairs_per_minute"] / results["shared, 1 worker"]["pairs_per_minute"]
    sharing = results["shared, 2 workers"]["pairs_per_minute"] / results["per-pair, 2 workers"]["pairs_per_minute"]
    print(f"2 workers / 1 worker: {two_vs_one:.2f}x; shared per-shape work / recomputed per pair (2 workers): "
          f"{sharing:.2f}x; maps identical in every configuration: {identical}")
    if args.json:
        from corrkit.threads import available_cores

        doc = {"benchmark": "batch_faust", "refine": "ifm", "refine_params": REFINE_PARAMS,
               "shapes": SHAPES, "pairs": len(pairs), "cores": available_cores(), "python": platform.python_version(),
               "configs": results, "speedup_2_vs_1_workers": two_vs_one, "speedup_sharing": sharing,
               "maps_identical": identical, "note": "machine shared with other jobs: provisional figures"}
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
