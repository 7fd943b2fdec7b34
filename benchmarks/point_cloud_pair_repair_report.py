"""Tables of the partner-repair study (benchmarks/point_cloud_pair_repair.py, point_cloud_pair_geodesics.py).

    python benchmarks/point_cloud_pair_repair_report.py

Prints one markdown table per results file: each pair's error (units of 1e-3 sqrt(area)) for every
variant, then each variant's mean (and the product's on the same pairs), for the contact pairs (the
record's failing training pairs) and the others.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
FILES = ("point_cloud_pair_repair_train.jsonl", "point_cloud_pair_repair_oracle_share_train.jsonl",
         "point_cloud_pair_geodesics_train.jsonl", "point_cloud_pair_repair_rounds2_train.jsonl",
         "point_cloud_pair_repair_oracle_target_train.jsonl", "point_cloud_pair_repair_region_train.jsonl",
         "point_cloud_pair_repair_region_one_train.jsonl")
#: The training pairs that fail on vertex clouds at 3-7 x the mesh error (docs/studies/point_clouds.md).
CONTACT_PAIRS = {(50, 67), (50, 57), (14, 66), (54, 76), (6, 23), (30, 36)}


def table(path: Path) -> str:
    """The markdown table of one results file."""
    by: dict[tuple[int, int], dict[str, dict]] = {}
    for line in path.read_text().splitlines():
        rec = json.loads(line)
        by.setdefault((rec["source"], rec["target"]), {})[rec["variant"]] = rec
    variants: list[str] = []
    for recs in by.values():
        variants += [v for v in recs if v not in variants]
    lines = ["| pair | " + " | ".join(variants) + " |", "|---" * (len(variants) + 1) + "|"]
    for (i, j), recs in by.items():
        cells = [f"{1000 * recs[v]['mean']:.1f}" if v in recs else "–" for v in variants]
        lines.append(f"| {i} → {j} | " + " | ".join(cells) + " |")
    for label, chosen in (("contact pairs", True), ("other pairs", False)):
        group = [recs for pair, recs in by.items() if (pair in CONTACT_PAIRS) == chosen]
        if not group:
            continue
        cells = []
        for v in variants:  # each variant against the product on the pairs it ran on
            both = [r for r in group if v in r and "product" in r]
            mean = sum(r[v]["mean"] for r in both) / max(len(both), 1)
            base = sum(r["product"]["mean"] for r in both) / max(len(both), 1)
            cells.append(f"**{1000 * mean:.1f}** ({len(both)})" if v == "product" or not both
                         else f"**{1000 * mean:.1f}** ({len(both)}; product {1000 * base:.1f})")
        lines.append(f"| **mean, {label}** | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    for name in FILES:
        path = RESULTS / name
        if path.exists():
            print(f"### {name}\n\n{table(path)}\n")
        else:
            print(f"### {name}: missing", file=sys.stderr)


if __name__ == "__main__":
    main()
