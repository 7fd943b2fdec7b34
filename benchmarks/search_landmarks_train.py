"""Training study: with how many correct landmarks does the plain descriptor fit still flip a map?

For each training pair (``correction_common.TRAIN_PAIRS``, shapes 0-79 only) and l = 1..5 correct
landmarks drawn from the ground truth (seeded per pair, nested: the first l of one draw), the fmap
initialiser runs with ``search="off"`` (the plain fit) and ``search="on"``, each refined by IFM*
(samples=500). A map counts as a symmetric flip when its error is above 50 x 1e-3 and its error
against the left-right mirrored ground truth is below half of it. This sets
``corrkit.initial.SEARCH_MAX_LANDMARKS``: the search runs by default up to the largest l at which
the plain fit still flips training maps.

    python benchmarks/search_landmarks_train.py --out benchmarks/results/search_landmarks_train.jsonl
    python benchmarks/search_landmarks_train.py --report benchmarks/results/search_landmarks_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import TRAIN_PAIRS  # noqa: E402
from ifm_common import recorded_keys  # noqa: E402

from corrkit.datasets import load_dataset  # noqa: E402
from corrkit.evaluation import mean_geodesic_error  # noqa: E402
from corrkit.pipeline import run_match  # noqa: E402
from corrkit.threads import set_thread_budget  # noqa: E402

COUNTS = (1, 2, 3, 4, 5)


def run(out: Path) -> None:
    """Append one JSON line per (pair, landmark count)."""
    set_thread_budget(1)
    data = load_dataset("faust_r")
    done = recorded_keys(out, lambda r: (r["pair"][0], r["pair"][1], r["landmarks"]))
    for i, j in TRAIN_PAIRS:
        src, tgt = f"tr_reg_{i:03d}", f"tr_reg_{j:03d}"
        source, target = data.load(src), data.load(tgt)
        gs, gt = data.ground_truth(src, tgt, shapes=(source, target))
        ms, mt = data.ground_truth(src, tgt, symmetric=True, shapes=(source, target))
        rows = np.random.default_rng(1000 * i + j).choice(len(gs), max(COUNTS), replace=False)
        for count in COUNTS:
            if (i, j, count) in done:
                continue
            lm = np.stack([gs[rows[:count]], gt[rows[:count]]], axis=1)
            rec = {"pair": [i, j], "landmarks": count}
            for search in ("off", "on"):
                res = run_match(source, target, lm, init_params={"search": search}, refiner="ifm",
                                refine_params={"samples": 500}, threads=1)
                rec[search] = {"error": mean_geodesic_error(res.p2p, gs, gt, source),
                               "mirrored": mean_geodesic_error(res.p2p, ms, mt, source)}
            with open(out, "a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(i, j, count, {k: round(rec[k]["error"] * 1e3, 1) for k in ("off", "on")}, flush=True)


def report(path: Path) -> None:
    """Per landmark count: flips of the plain fit and of the search, and mean errors."""
    recs = [json.loads(line) for line in path.read_text().splitlines()]
    print("| landmarks | pairs | plain fit: flips | plain fit: mean | search: flips | search: mean |")
    print("|---|---|---|---|---|---|")
    for count in COUNTS:
        rs = [r for r in recs if r["landmarks"] == count]
        if not rs:
            continue

        flips = {key: sum(r[key]["error"] > 0.05 and r[key]["mirrored"] < 0.5 * r[key]["error"] for r in rs)
                 for key in ("off", "on")}
        mean = {key: 1e3 * np.mean([r[key]["error"] for r in rs]) for key in ("off", "on")}
        print(f"| {count} | {len(rs)} | {flips['off']} | {mean['off']:.1f} | {flips['on']} | {mean['on']:.1f} |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path)
    ap.add_argument("--report", type=Path)
    args = ap.parse_args()
    if args.report:
        report(args.report)
    else:
        run(args.out)
