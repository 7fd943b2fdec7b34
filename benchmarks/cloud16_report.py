"""Round 16's tables (docs/studies/cloud16.md) from benchmarks/results/cloud16/flips_*.jsonl.

Per pair: the PCA of 12 (the product before round 16), the noise gate, and the choices between the
two maps without ground truth (:mod:`cloud16_flips`): by the result's confidence, by its fold
share, by the start's confidence. Errors x 1000 (units of sqrt(area)); "flipped" counts maps
over 50.

    python benchmarks/cloud16_report.py [--sets contact,control,test]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "results" / "cloud16"
CONTACT = [(50, 67), (50, 57), (14, 66), (54, 76), (6, 23), (30, 36), (55, 66), (45, 57), (26, 60), (17, 57),
           (47, 56), (26, 53), (3, 37), (27, 41), (7, 58), (16, 47)]
CONTROL = [(21, 24), (1, 5), (51, 64), (39, 48), (44, 74), (53, 64), (31, 68), (2, 61), (1, 68), (32, 33)]
FLIPPED = 50.0


def records(name: str) -> dict[tuple[int, int], dict]:
    """``(source, target) -> record`` of ``flips_<name>.jsonl`` (first wins)."""
    out: dict[tuple[int, int], dict] = {}
    path = HERE / f"flips_{name}.jsonl"
    for line in path.read_text().splitlines() if path.exists() else []:
        if line.strip():
            r = json.loads(line)
            out.setdefault((r["source"], r["target"]), r)
    return out


def choose(a: dict, b: dict, key: str, higher: bool) -> dict:
    """``a`` unless ``b``'s ``key`` is strictly better (higher, or lower when not ``higher``)."""
    return b if (b[key] > a[key] if higher else b[key] < a[key]) else a


def columns(pairs: list, suffix: str = "") -> dict[str, dict]:
    """Column name -> ``pair -> error x 1000`` for the pairs both settings ran."""
    gate, wide = records("gate" + suffix), records("pca12" + suffix)
    both = [p for p in pairs if p in gate and p in wide]
    err = lambda r: 1000.0 * r["result_mean"]  # noqa: E731
    return {
        "PCA of 12 (before)": {p: err(wide[p]) for p in both},
        "gate": {p: err(gate[p]) for p in both},
        "gate or 12 by confidence": {p: err(choose(gate[p], wide[p], "result_confidence", True)) for p in both},
        "by fold": {p: err(choose(gate[p], wide[p], "result_fold", False)) for p in both},
        "by start confidence": {p: err(choose(gate[p], wide[p], "start_confidence", True)) for p in both},
    }


def table(cols: dict[str, dict], title: str) -> None:
    """A markdown table of the columns and one summary line per column."""
    names = list(cols)
    base = cols[names[0]]
    pairs = list(base)
    print(f"**{title}**\n")
    print("| pair | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for p in pairs:
        print(f"| {p[0]} → {p[1]} | " + " | ".join(f"{cols[c][p]:.1f}" for c in names) + " |")
    print()
    for c in names:
        v = np.array([cols[c][p] for p in pairs])
        b = np.array([base[p] for p in pairs])
        change = 100 * (v.mean() / b.mean() - 1)
        print(f"- {c}: mean {v.mean():.1f} on {len(v)} pairs ({names[0]} {b.mean():.1f}, {change:+.1f} %); "
              f"flipped (> {FLIPPED:g}): {int((v > FLIPPED).sum())}; better / worse by > 2: "
              f"{int((v < b - 2).sum())} / {int((v > b + 2).sum())}")
    print()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default="contact,control")
    args = ap.parse_args(argv)
    for s in args.sets.split(","):
        if s == "test":
            import ifm_common as ic

            table(columns(ic.test_pairs_80_89(), "_test"), "test pairs 80-89 (vertex clouds)")
        else:
            table(columns(CONTACT if s == "contact" else CONTROL), f"{s} pairs (training)")


if __name__ == "__main__":
    main()
