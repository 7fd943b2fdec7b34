"""The time cost of ``partial_hypotheses=branched`` against ``refined`` on 2-landmark plane cuts, in one process.

Round 15 compared the two from separate runs on a loaded machine, which is no measurement. Here each
cut is matched by the product (``fmap partial=auto``, ``ifm partial=auto``) with both settings in
the order A B B A (fresh shapes for every run, so no spectral data is shared), and the ratio of the
initialiser's and the whole match's wall times is taken per cut; the median ratio is reported.

    python benchmarks/plane16_branch_time.py --from benchmarks/results/plane16/fresh_seed8_raw.jsonl --cuts 4 \
        --out benchmarks/results/plane16/branch_time.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plane15_flips as pf  # noqa: E402


def one(i: int, t: int, seed: int, hypotheses: str) -> dict:
    """Wall times (s) of the initialiser, the refiner and the whole match of one setting."""
    from corrkit.pipeline import run_match

    M, T, lm, _, _ = pf.cut_pair(i, t, seed)
    t0 = time.perf_counter()
    result = run_match(M, T, lm, "fmap", {"partial": "auto", "partial_hypotheses": hypotheses}, "ifm",
                       {"partial": "auto"}, threads=1)
    total = time.perf_counter() - t0
    return {"total": total, **{k: float(v) for k, v in result.timings.items()},
            "p2p_hash": int(np.asarray(result.p2p, np.int64).sum())}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="records", required=True, help="plane15_flips.py records (2-landmark cuts taken)")
    ap.add_argument("--cuts", type=int, default=4)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    recs = [json.loads(line) for line in Path(args.records).read_text().splitlines()]
    recs = [r for r in recs if r["landmarks"] == 2][: args.cuts]
    out = Path(args.out)
    for r in recs:
        key = (r["source"], r["target"], r["seed"])
        runs = {"refined": [], "branched": []}
        for h in ("refined", "branched", "branched", "refined"):
            runs[h].append(one(*key, h))
        row = {"source": key[0], "target": key[1], "seed": key[2], "runs": runs}
        stages = [k for k in runs["refined"][0] if k != "p2p_hash"]
        row["ratio"] = {k: float(np.mean([b[k] for b in runs["branched"]]) / np.mean([a[k] for a in runs["refined"]]))
                        for k in stages}
        with out.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(key, {k: round(v, 2) for k, v in row["ratio"].items()},
              {h: round(float(np.mean([x["total"] for x in v])), 1) for h, v in runs.items()}, flush=True)


if __name__ == "__main__":
    main()
