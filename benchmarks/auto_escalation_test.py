"""Issue 16, round 12: the test pairs the escalation touches, a bit-check, and the merged record.

The escalation depends only on the kept map's confidence, which the round-10 test record holds
(``settings.search.search.confidence``). So, with the rule fixed on training:

- ``list``: the test pairs whose kept confidence is below ``--below`` (read from the record's
  confidence values only; no error is read), one ``i-j`` a line, for ``auto_bench_test.py --only``;
- ``bitcheck``: on the first ``--count`` test pairs that do not trigger, the product's initial map with
  the escalation on (default) and off (``escalate_below=0``) must be identical (``C`` bit for bit),
  and the search's record equal to the round-10 record's (candidates' scores, selection, confidence);
- ``merge``: the round-10 record with the re-run pairs replaced by a new run's, written to ``--out``.

    python benchmarks/auto_escalation_test.py list > benchmarks/results/auto12/test_escalating_pairs.txt
    python benchmarks/auto_escalation_test.py bitcheck --count 2
    python benchmarks/auto_escalation_test.py merge --new benchmarks/results/auto12/auto_test_escalated.jsonl \\
        --out benchmarks/results/auto12/auto_test190_escalation.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "benchmarks/results/auto10/auto_test190_confidence.jsonl"


def kept_confidence(rec: dict) -> float:
    """The kept map's confidence of one test record (the largest of the confidence check's values)."""
    return float(max(rec["settings"]["search"]["search"]["confidence"]["confidence"]))


def records() -> list[dict]:
    """The round-10 test records, in their order."""
    return [json.loads(x) for x in RECORD.read_text().splitlines() if x.strip()]


def bitcheck(count: int, below: float) -> int:
    """Number of differences on the first ``count`` non-triggering pairs (see the module docstring)."""
    from corrkit.datasets import load_dataset
    from corrkit.pipeline import initial_map
    from corrkit.registry import registry
    from corrkit.threads import blas_threads, set_thread_budget

    set_thread_budget(1)
    data = load_dataset("faust_r")
    spec = registry().get("initialiser", "fmap")
    bad = 0
    for rec in [r for r in records() if kept_confidence(r) >= below][:count]:
        i, j = rec["pair"]
        M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
        with blas_threads(1):
            for s in (M, N):
                s.eigenbasis(100)
            on = initial_map(M, N, None, "fmap", spec.resolve({}))
            off = initial_map(M, N, None, "fmap", spec.resolve({"escalate_below": 0.0}))
        same = np.array_equal(on.C, off.C) and np.array_equal(on.p2p, off.p2p)
        old = rec["settings"]["search"]["search"]
        new = on.info["search"]
        same_record = (new["candidates"] == old["candidates"] and new["selected"] == old["selected"]
                       and new["confidence"] == old["confidence"])
        print(f"{i}-{j}: kept confidence {kept_confidence(rec):.3f}; C and p2p with/without the escalation "
              f"identical: {same}; search record equal to round 10's: {same_record}")
        bad += (not same) + (not same_record)
    return bad


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("action", choices=("list", "bitcheck", "merge"))
    ap.add_argument("--below", type=float, default=None, help="default: corrkit.escalation.ESCALATE_BELOW")
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--new")
    ap.add_argument("--out")
    args = ap.parse_args()
    from corrkit.escalation import ESCALATE_BELOW

    below = ESCALATE_BELOW if args.below is None else args.below
    if args.action == "list":
        for rec in records():
            if kept_confidence(rec) < below:
                print(f"{rec['pair'][0]}-{rec['pair'][1]}")
    elif args.action == "bitcheck":
        sys.exit(1 if bitcheck(args.count, below) else 0)
    else:
        new = {tuple(r["pair"]): r for r in map(json.loads, Path(args.new).read_text().splitlines()) if r}
        with open(args.out, "w") as out:
            for rec in records():
                out.write(json.dumps(new.get(tuple(rec["pair"]), rec)) + "\n")
        print(f"{len(new)} pairs replaced of {len(records())}", file=sys.stderr)


if __name__ == "__main__":
    main()
