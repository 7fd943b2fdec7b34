"""Full IFM on the 190 test pairs with the search's confidence check, merged from three bench runs.

The check changes the selected hypothesis on 4 of 190 test pairs (``auto_test190_confidence.jsonl``
against round 8's ``auto_test190_twist.jsonl``); every other pair's initial map, hence its full IFM,
is the one of round 8. So full IFM comes from, in order: the re-run of those 4 pairs
(``auto10/faust190_confidence_changed_ifm.json``), round 8's re-run of 18 pairs
(``faust190_twist_changed_ifm.json``), and the first full run (``faust190_auto_search_ifm.json``).

    corrkit bench --dataset faust_r --pairs benchmarks/results/auto10/confidence_changed_pairs.txt --settings auto \\
        --methods init,ifm:samples=500,ifm --threads 1 --eig-cache --no-curves \\
        --json benchmarks/results/auto10/faust190_confidence_changed_ifm.json
    python benchmarks/auto_confidence_full_ifm.py
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

RESULTS = Path(__file__).parent / "results"
SOURCES = ("auto10/faust190_confidence_changed_ifm.json", "faust190_twist_changed_ifm.json",
           "faust190_auto_search_ifm.json")


def full_ifm_errors() -> dict[tuple[int, int], float]:
    """Full IFM's mean error (units of sqrt(area)) per test pair, from the first file that has the pair."""
    errors: dict[tuple[int, int], float] = {}
    for name in SOURCES:
        for rec in json.loads((RESULTS / name).read_text())["per_pair"]:
            pair = (int(rec["source"][-3:]), int(rec["target"][-3:]))
            errors.setdefault(pair, rec["settings"]["auto"]["methods"]["ifm"]["mean"])
    return errors


def main() -> None:
    """Print the merged table (units 1e-3 sqrt(area)) and the pairs above 50."""
    errors = full_ifm_errors()
    values = [1000 * v for v in errors.values()]
    above = sorted((p, round(1000 * v)) for p, v in errors.items() if v > 0.05)
    print(f"{len(values)} pairs: full IFM mean {statistics.mean(values):.1f}, median {statistics.median(values):.1f}, "
          f"> 50: {len(above)} {above}")


if __name__ == "__main__":
    main()
