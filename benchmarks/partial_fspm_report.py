"""Tables of ``partial_fspm.py`` records: per variant, mean error on the kept part of the start and after
IFM, seconds, and the cuts on which it beats / loses to the product (by more than 0.5e-3 sqrt(area)).

    python benchmarks/partial_fspm_report.py benchmarks/results/partial_fspm_train_lm2.jsonl ...
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from partial_shapes import records_by_pair  # noqa: E402


def table(path: str) -> str:
    """The markdown table of one records file (cuts on which every variant ran)."""
    pairs = records_by_pair(path)
    variants: list[str] = []
    for recs in pairs.values():
        for r in recs:
            if r["variant"] not in variants:
                variants.append(r["variant"])
    full = {p: {r["variant"]: r for r in recs} for p, recs in pairs.items()}
    full = {p: v for p, v in full.items() if all(x in v for x in variants)}
    lines = [f"{Path(path).name}: {len(full)} cuts", "",
             "| variant | start | after IFM | seconds | better / worse than the product |", "|---|---|---|---|---|"]
    for v in variants:
        init = np.mean([c[v]["init"] for c in full.values()]) * 1000
        mean = np.mean([c[v]["mean"] for c in full.values()]) * 1000
        secs = np.mean([c[v]["seconds"] for c in full.values()])
        if v == "product" or "product" not in variants:
            vs = ""
        else:
            d = np.array([c[v]["mean"] - c["product"]["mean"] for c in full.values()]) * 1000
            vs = f"{int((d < -0.5).sum())} / {int((d > 0.5).sum())}"
        lines.append(f"| {v} | {init:.1f} | {mean:.1f} | {secs:.0f} | {vs} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    for path in (argv if argv is not None else sys.argv[1:]):
        print(table(path) + "\n")


if __name__ == "__main__":
    main()
