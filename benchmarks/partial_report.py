"""Tables of the partial-shape benchmark after the landmark start (issue 14), for docs/point_clouds.md.

Runs whose code changed (partial-aware ``target:*:auto`` and ``source:ifm:auto``) come from
``partial_test_v3.jsonl``; the runs that ignore partiality (``partial=off``, code unchanged) from the
earlier ``partial_test.jsonl``. Each table is over the pairs all its rows share. Hole cuts:
``partial_test_holes.jsonl``.

    python benchmarks/partial_report.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from point_clouds_report import _rows, partial_tables  # noqa: E402


def main() -> None:
    full = _rows("point_clouds_test.jsonl")
    new = _rows("partial_test_v3.jsonl")
    old = [r for r in _rows("partial_test.jsonl") if r["run"].endswith(":off")]
    sys.stdout.write("## Partial shapes, plane cuts: partial-aware IFM alone\n\n")
    sys.stdout.write(partial_tables([r for r in new if r["run"] == "target:ifm:auto"], full))
    sys.stdout.write("## Partial shapes, plane cuts: every run\n\n" + partial_tables(new + old, full))
    holes = _rows("partial_test_holes.jsonl")
    if holes:
        sys.stdout.write("## Partial shapes, hole cuts (3 geodesic balls)\n\n" + partial_tables(holes, full))


if __name__ == "__main__":
    main()
