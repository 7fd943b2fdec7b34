"""The FAUST_r ground-truth lines flagged by ``benchmarks/faust_gt_check.py --geodesic``, for scoring without them.

``faust_gt_check_all.jsonl`` holds every line (1-based) whose vertex lies more than 0.1 sqrt(area)
along the surface from its template neighbours' vertices, on the 58 shapes checked: 000-007, the
29 other shapes of the confidence study's training pairs, 077 and 080-099 (docs/studies/results.md, "Known
issues of the datasets"). Every shape of ``correction_common``'s train, faust45 and cross20 pairs
is among them. A pair's row k is flawed when line k + 1 is flagged on its source or its target.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np

FLAG_FILE = Path(__file__).resolve().parent / "results" / "faust_gt_check_all.jsonl"
#: Shapes the geodesic check covered (000-007 from a run cut off after 007, hence no summary line there).
CHECKED = set(range(0, 8)) | {9, 10, 17, 22, 26, 27, 29, 33, 38, 39, 41, 45, 46, 47, 50, 55, 56, 61, 62, 64, 67,
                              68, 70, 72, 74, 75, 76, 77, 78, 79} | set(range(80, 100))


@lru_cache(maxsize=1)
def flagged_lines() -> dict[int, frozenset[int]]:
    """``{shape: 0-based rows}`` of the lines the geodesic check flagged."""
    out: dict[int, set[int]] = {}
    for line in FLAG_FILE.read_text().splitlines():
        r = json.loads(line)
        if r.get("check") == "geodesic" and not r.get("summary"):
            out.setdefault(int(r["shape"]), set()).add(int(r["line"]) - 1)
    return {k: frozenset(v) for k, v in out.items()}


def clean_rows(spec, n_rows: int) -> np.ndarray:
    """``(n_rows,)`` bool: the pair's ground-truth rows not flagged on either shape (all True for cat_lion)."""
    keep = np.ones(n_rows, dtype=bool)
    if isinstance(spec, str):
        return keep
    for shape in spec:
        if shape not in CHECKED:
            raise SystemExit(f"shape {shape} was not checked by faust_gt_check.py --geodesic")
        rows = [r for r in flagged_lines().get(shape, ()) if r < n_rows]
        keep[rows] = False
    return keep


def clean_vertex_errors(pair, spec, p2p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(target vertices, errors)`` like ``Pair.vertex_errors`` over the unflagged rows only (first row per vertex)."""
    keep = clean_rows(spec, len(pair.gt_target))
    rows = np.flatnonzero(keep)
    verts, first = np.unique(pair.gt_target[rows], return_index=True)
    return verts, pair.errors(p2p)[rows[first]]
