"""Issue 16, round 8: where the right map is lost, from the records of auto_failset.py (training only).

For each pair where the product's rule (replayed, ``auto_failset_report.twist_pick``) selects a
failing coarse map, the stage-1 positions (0-based, among the distinct coarse candidates ordered by
``coarse_rank``) of every candidate with coarse error below 50 are listed and the pair is classed:

- (a) no right candidate among all the distinct coarse candidates;
- (b) a right candidate exists, but only below the 3 finalists;
- (c) a right candidate is among the finalists and the twist stage did not choose it.

Then, over the pairs that succeed, which hypotheses the selected right map comes from (the plain
fit or a sign prior),
and whether the plain fit's own coarse map is right there; over all pairs, how many distinct coarse
candidates are right; for the failures also the best coarse error among all candidates, the best
error against the mirrored ground truth (a right map's left-right turn would be below 50) and the best
error of the finalists' maps refined on 2000 samples to k = 80 (``r_e``, where recorded).

    python benchmarks/auto_failset_lost.py results/auto_failset.jsonl results/auto_failset_study120.jsonl
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

from auto_failset_report import FAIL, kind, twist_pick

FINALISTS = 3


def source(c: dict) -> str:
    """'fit' when the plain fit is among the candidate's hypotheses, else 'signs'."""
    return "fit" if "fit" in c["labels"] else "signs"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--right", type=float, default=FAIL,
                    help="a candidate counts as right below this coarse error (a near miss: e.g. 0.065)")
    args = ap.parse_args()
    recs = [json.loads(x) for p in args.paths for x in open(p) if x.strip()]
    classes: dict[str, list[str]] = {"a": [], "b": [], "c": []}
    print("| pair | selected (kind) | distinct candidates | right ones at stage-1 positions | best e "
          "| best mirrored s | best refined r_e | class |")
    print("|---|---|---|---|---|---|---|---|")
    ok_src: Counter = Counter()
    n_right: Counter = Counter()
    single: Counter = Counter()
    for r in recs:
        cands = r["candidates"]
        p = twist_pick(cands)
        right = [n for n, c in enumerate(cands) if c["e"] <= args.right]
        n_right[min(len(right), 5)] += 1
        if len(right) == 1:
            single[source(cands[right[0]])] += 1
        name = f"{r['pair'][0]}-{r['pair'][1]}"
        fit_right = any(c["e"] <= FAIL and source(c) == "fit" for c in cands)
        if cands[p]["e"] <= FAIL:
            ok_src[f"selected from the {source(cands[p])}"] += 1
            ok_src["the plain fit's coarse map is right" if fit_right else "only sign priors give a right map"] += 1
            continue
        r_e = [c["r_e"] for c in cands if "r_e" in c]
        rbest = f"{min(r_e) * 1e3:.0f} (of {len(r_e)})" if r_e else "–"
        cl = "a" if not right else ("c" if right[0] < FINALISTS else "b")
        classes[cl].append(name)
        print(f"| {name} | {cands[p]['e'] * 1e3:.0f} ({kind(cands[p])}) | {len(cands)} | "
              f"{', '.join(str(n) for n in right) or '–'} | {min(c['e'] for c in cands) * 1e3:.0f} | "
              f"{min(c['s'] for c in cands) * 1e3:.0f} | {rbest} | {cl} |")
    print(f"\n{len(recs)} pairs, {sum(map(len, classes.values()))} failures of the product rule:")
    for cl, names in classes.items():
        print(f"  ({cl}) {len(names)}: {' '.join(names)}")
    print(f"\nthe {len(recs) - sum(map(len, classes.values()))} successful pairs:")
    for k, v in ok_src.most_common():
        print(f"  {v}: {k}")
    print("\npairs by number of right distinct coarse candidates (5 = 5 or more):",
          dict(sorted(n_right.items())))
    print("pairs with a single right candidate, by its source:", dict(single))


if __name__ == "__main__":
    main()
