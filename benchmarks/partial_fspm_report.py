"""Tables of ``partial_fspm.py`` records: per variant, mean error on the kept part of the start and after
IFM, median after IFM, seconds, the cuts on which it beats / loses to the product (by more than 0.5e-3 sqrt(area)),
and the mean of the better of it and the product on each cut (an oracle choice).

    python benchmarks/partial_fspm_report.py [--detected] benchmarks/results/partial_fspm_train_lm2.jsonl ...

``--detected`` keeps the cuts on which ``partial=auto`` took the cut target for a part (the product's
``start`` is recorded); on the others the product matched the pair as complete (the cut of a larger body
has 0.9 or more of the source's area).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from partial_shapes import records_by_pair  # noqa: E402


def table(path: str, detected: bool = False) -> str:
    """The markdown table of one records file (cuts on which every variant ran); ``detected``: only the cuts
    on which the product took the cut for a partial target (its ``start`` is recorded)."""
    pairs = records_by_pair(path)
    if detected:
        pairs = {p: recs for p, recs in pairs.items()
                 if all(r.get("start") is not None for r in recs if r["variant"] == "product")}
    variants: list[str] = []
    for recs in pairs.values():
        for r in recs:
            if r["variant"] not in variants:
                variants.append(r["variant"])
    full = {p: {r["variant"]: r for r in recs} for p, recs in pairs.items()}
    full = {p: v for p, v in full.items() if all(x in v for x in variants)}
    lines = [f"{Path(path).name}: {len(full)} cuts" + (" (partiality detected by the product)" if detected else ""),
             "",
             "| variant | start | after IFM | median after IFM | seconds | better / worse than the product | "
             "oracle of it and the product |", "|---|---|---|---|---|---|---|"]
    for v in variants:
        init = np.mean([c[v]["init"] for c in full.values()]) * 1000
        mean = np.mean([c[v]["mean"] for c in full.values()]) * 1000
        secs = np.mean([c[v]["seconds"] for c in full.values()])
        median = np.median([c[v]["mean"] for c in full.values()]) * 1000
        oracle = ""
        if v == "product" or "product" not in variants:
            vs = ""
        else:
            d = np.array([c[v]["mean"] - c["product"]["mean"] for c in full.values()]) * 1000
            vs = f"{int((d < -0.5).sum())} / {int((d > 0.5).sum())}"
            oracle = f"{np.mean([min(c[v]['mean'], c['product']['mean']) for c in full.values()]) * 1000:.1f}"
        lines.append(f"| {v} | {init:.1f} | {mean:.1f} | {median:.1f} | {secs:.0f} | {vs} | {oracle} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    args = list(argv if argv is not None else sys.argv[1:])
    detected = "--detected" in args
    for path in (a for a in args if a != "--detected"):
        print(table(path, detected) + "\n")


if __name__ == "__main__":
    main()
