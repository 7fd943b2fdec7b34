"""Control for the error profile of plane cuts: the same pairs matched on the *uncut* target (round 16).

``plane16_report.py`` shows the product's error on a plane-cut target rising towards the cut. That
could be the cut (the part's spectrum and geodesics change near its boundary) or the regions a plane
happens to cut (limbs, hands). Here each record's source is matched by the product to the full
target with the same landmarks the cut kept, and the error of that map on the cut's kept vertices is
profiled in the same bands of distance to the cut (:data:`plane16_scores.BANDS`).

    python benchmarks/plane16_full_control.py benchmarks/results/plane16/fresh_seed8_raw.jsonl --landmarks 2 \
        --out benchmarks/results/plane16/full_control.jsonl
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import plane15_flips as pf  # noqa: E402
from plane16_scores import band_profile  # noqa: E402
from point_clouds import correspondence_lines  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("records")
    ap.add_argument("--landmarks", type=int, default=2, help="only cuts that kept this many landmarks")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.pipeline import run_match
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    evaluator = ic.Evaluator()
    for r in ic.pending_records(args.records, out):
        i, t, seed = r["source"], r["target"], r["seed"]
        if r["landmarks"] != args.landmarks:
            continue
        pf.CUT = r.get("cut") or "plane"
        M = ic.load_shape(i)
        N = ic.load_shape(t)
        T, kept, _ = pf.cut_with_seed(t, seed)
        lm = ic.landmarks(i, t)
        lm = lm[np.isin(lm[:, 1], kept)]  # the landmarks the cut kept, in the full target's indices
        result = run_match(M, N, lm, "fmap", {}, "ifm", {}, threads=1)
        p2p = np.asarray(result.p2p, dtype=np.int64)[kept]
        gt = correspondence_lines(i, t)[kept]
        ok = gt >= 0
        err = np.full(len(kept), np.nan)
        err[ok] = evaluator.distances(i)[gt[ok], p2p[ok]] / np.sqrt(M.area)
        row = {"source": i, "target": t, "seed": seed, "landmarks": int(len(lm)),
               "full_on_kept": float(np.nanmean(err)), "profile": band_profile(T, r["ratio"], err)}
        ic.append_record(row, out)
        print(f"{i:03d}->{t:03d} full map on the kept part {1000 * row['full_on_kept']:.1f}",
              [None if e is None else round(1000 * e, 1) for e, _ in row["profile"]], flush=True)


if __name__ == "__main__":
    main()
