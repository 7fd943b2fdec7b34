"""How ``partial=auto`` decides on training pairs: area ratio, boundary excess, the detected side.

For every pair of ``ifm_common.train_pairs(N)`` (training shapes 0-79 only) it measures the complete
pair (source i, target j), the plane cut of j and the hole cut of j (``partial_shapes.cut``, the
benchmark's cuts) against i: the raw area ratio ``area(cut) / area(source)``, each shape's boundary
length over the square root of its own area, and what :func:`corrkit.partial.detect_partiality`
decides. A cut target whose raw area is not under ``AUTO_AREA_RATIO`` of the source's (a cut of a
larger body) was matched as complete, or with the wrong side, before the boundary-alone rule.

    python benchmarks/partial_detection_study.py --pairs 100 --out benchmarks/results/partial_detection_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import ifm_common as ic
import partial_shapes as ps

from corrkit.partial import boundary_length, detect_partiality


def describe(source, target) -> dict:
    """The detection's inputs and result for one pair."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = detect_partiality(source, target, "auto")
    return {"area_ratio": float(target.area / source.area),
            "boundary_source": float(boundary_length(source) / math.sqrt(source.area)),
            "boundary_target": float(boundary_length(target) / math.sqrt(target.area)),
            "detected": None if found is None else found.side}


def main(argv=None) -> None:
    """Record every training pair's complete, plane-cut and hole-cut detection; print the counts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=100)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    rows = []
    for i, j in ic.train_pairs(args.pairs):
        M = ic.load_shape(i)
        for kind in ("complete", "plane", "holes"):
            T = ic.load_shape(j) if kind == "complete" else ps.cut(j, kind)[0]
            rows.append({"source": i, "target": j, "kind": kind, **describe(M, T)})
    args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    for kind, want in (("complete", None), ("plane", "target"), ("holes", "target")):
        sub = [r for r in rows if r["kind"] == kind]
        right = sum(r["detected"] == want for r in sub)
        larger = [r for r in sub if r["area_ratio"] >= 0.9]
        excess = sorted(r["boundary_target"] - r["boundary_source"] for r in sub)
        print(f"{kind:8s} {len(sub)} pairs: detected as {want}: {right}; raw area ratio >= 0.9: {len(larger)} "
              f"(of them right: {sum(r['detected'] == want for r in larger)}); boundary excess "
              f"min {excess[0]:.3f} max {excess[-1]:.3f}", flush=True)


if __name__ == "__main__":
    main()
