"""Consistency of the FAUST_r ground truth: rows (.vts lines) whose vertex is not where its neighbours are.

Line k of every ``.vts`` file is the same point of the FAUST template, so on every shape the
vertices of lines near k (on the template) lie near line k's vertex. For each line k, its
``--neighbours`` nearest lines are taken on two reference shapes (000 and 010: two people, their
union, so a wrong line on one reference does not hide a wrong line elsewhere); on each shape s the
line's *deviation* is the distance, in units of sqrt(area(s)), from line k's vertex to the median
position of its neighbours' vertices. A correct line deviates by about one edge (0.01-0.02); a
line whose vertex sits on another part of the body deviates by a large fraction of sqrt(area).

That check is Euclidean: it misses a line whose vertex lies on a part of the body that touches
the right one (on FAUST_r 077 a leg against the other, 0.02 sqrt(area) apart in space but about
1.0 along the surface). ``--geodesic`` therefore also measures, on the shapes given, each line's
median *geodesic* distance to its neighbours' vertices (heat method, 5,000 solves per shape,
about 20 s at 5k vertices), which is about 0.02 for a correct line.

Reports every line above ``--threshold`` (default 0.1 sqrt(area)) and what it does to the usual
error of a pair: a map exact everywhere else is charged, at that line, the geodesic distance on
the source between the line's vertex and the true point's (about the deviation), divided by the
5,000 lines. Results: one JSON line per flagged (shape, line) in ``--out`` (docs/studies/results.md,
"Known issues of the datasets").

``--impact SET`` (after a check, from its ``--out`` file): for each pair of the set
(``correction_common.pair_set``) whose automatic-setting IFM maps were stored by
``benchmarks/correction_maps.py``, the mean error over all 5,000 lines and without the lines the
geodesic check flagged on either shape, and how much those lines would charge a map that is
right there (their deviations / 5,000).

    python benchmarks/faust_gt_check.py --geodesic 77,80-89 --out benchmarks/results/faust_gt_check.jsonl
    python benchmarks/faust_gt_check.py --shapes 0-0 --impact faust45 --out benchmarks/results/faust_gt_check.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def positions(i: int) -> np.ndarray:
    """``(5000, 3)``: the vertex of every ground-truth line of shape i, in sqrt(area) units."""
    shape = ic.load_shape(i)
    return shape.vertices[ic.gt_rows(i)] / np.sqrt(shape.area)


def neighbour_lines(references: tuple[int, ...], count: int) -> np.ndarray:
    """``(5000, r * count)``: each line's ``count`` nearest other lines on each reference shape."""
    from scipy.spatial import cKDTree

    out = []
    for ref in references:
        P = positions(ref)
        out.append(cKDTree(P).query(P, count + 1)[1][:, 1:])
    return np.concatenate(out, axis=1)


def deviations(i: int, neighbours: np.ndarray) -> np.ndarray:
    """``(5000,)``: each line's distance to the median of its neighbours' vertices on shape i."""
    P = positions(i)
    return np.linalg.norm(P - np.median(P[neighbours], axis=1), axis=1)


def geodesic_deviations(i: int, neighbours: np.ndarray, chunk: int = 500) -> np.ndarray:
    """``(5000,)``: each line's median geodesic distance on shape i to its neighbours' vertices (sqrt(area))."""
    from corrkit.geodesics import geodesic_solver

    shape = ic.load_shape(i)
    rows = ic.gt_rows(i)
    solver = geodesic_solver(shape)
    out = np.empty(len(rows))
    for start in range(0, len(rows), chunk):
        lines = np.arange(start, min(start + chunk, len(rows)))
        D = np.asarray(solver.distances(rows[lines].tolist())) / np.sqrt(shape.area)  # (c, n)
        out[lines] = np.median(D[np.arange(len(lines))[:, None], rows[neighbours[lines]]], axis=1)
    return out


def impact(set_name: str, flagged_file: Path) -> dict:
    """Mean errors of the stored IFM maps of ``set_name`` with and without the geodesically flagged lines."""
    from correction_common import load_pair, pair_set
    from correction_maps import load as load_maps

    from corrkit.constraints import landmark_distances

    flagged: dict[int, dict[int, float]] = {}
    for line in flagged_file.read_text().splitlines():
        r = json.loads(line)
        if r.get("check") == "geodesic" and not r.get("summary"):
            flagged.setdefault(r["shape"], {})[r["line"] - 1] = r["deviation"]
    checked = {i for x in flagged_file.read_text().splitlines() if '"summary"' in x and '"geodesic"' in x
               for i in json.loads(x).get("shape_list", [])}
    rows = []
    for spec in pair_set(set_name):
        maps = load_maps("ifm", set_name, f"{spec[0]:03d}-{spec[1]:03d}", "auto")
        lines = sorted(set(flagged.get(spec[0], {})) | set(flagged.get(spec[1], {})))
        if maps is None:
            continue
        pair = load_pair(spec)
        n = len(pair.gt_source)
        err_all = float(maps["mean_error"])
        charged = sum(max(flagged.get(spec[0], {}).get(k, 0.0), flagged.get(spec[1], {}).get(k, 0.0))
                      for k in lines) / n
        err_lines = np.zeros(0)
        if lines:
            D = landmark_distances(pair.source, pair.gt_source[lines]) / np.sqrt(pair.source.area)
            err_lines = D[np.arange(len(lines)), maps["p2p"][pair.gt_target[lines]]]
        without = (err_all * n - err_lines.sum()) / (n - len(lines))
        rows.append({"pair": pair.name, "flagged_lines": len(lines), "mean_all": err_all,
                     "mean_without": float(without), "charged_if_right": float(charged)})
        if lines:
            print(f"{pair.name}: {len(lines)} flagged lines, mean error {1000 * err_all:.2f} -> {1000 * without:.2f} "
                  f"without them (x 1/1000 sqrt(area)); a map right there is charged {1000 * charged:.2f}", flush=True)
    out = {"set": set_name, "pairs": len(rows), "pairs_with_flagged_lines": sum(r["flagged_lines"] > 0 for r in rows),
           "mean_all": float(np.mean([r["mean_all"] for r in rows])),
           "mean_without": float(np.mean([r["mean_without"] for r in rows])),
           "mean_charged_if_right": float(np.mean([r["charged_if_right"] for r in rows])),
           "shapes_checked": sorted(checked)}
    print(f"{set_name}: {out['pairs']} pairs ({out['pairs_with_flagged_lines']} with flagged lines): mean error "
          f"{1000 * out['mean_all']:.2f} -> {1000 * out['mean_without']:.2f} without the flagged lines; a map right "
          f"at them would be charged {1000 * out['mean_charged_if_right']:.2f} on average")
    return {"impact": out, "per_pair": rows}


def _shapes(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if part:
            lo, _, hi = part.partition("-")
            out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default="0-99")
    ap.add_argument("--neighbours", type=int, default=8)
    ap.add_argument("--threshold", type=float, default=0.1)
    ap.add_argument("--geodesic", default="", help="shapes to check along the surface too, e.g. 77 or 0-79")
    ap.add_argument("--out", type=Path, help="JSON lines: every flagged line, and a summary per check")
    ap.add_argument("--impact", default="", help="a pair set: mean errors without the flagged lines (reads --out)")
    args = ap.parse_args(argv)
    if args.impact:
        result = impact(args.impact, args.out)
        _log(args.out.with_name(args.out.stem + f"_impact_{args.impact}.jsonl"), result)
        return 0
    neighbours = neighbour_lines((0, 10), args.neighbours)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("")
    for kind, shapes, measure in (("euclidean", _shapes(args.shapes), deviations),
                                  ("geodesic", _shapes(args.geodesic), geodesic_deviations)):
        flagged, typical = 0, []
        for i in shapes:
            d = measure(i, neighbours)
            typical.append(float(np.median(d)))
            rows = ic.gt_rows(i)
            for k in np.flatnonzero(d > args.threshold):
                flagged += 1
                vertex = int(rows[k])
                rec = {"check": kind, "shape": i, "line": int(k) + 1, "vertex": vertex, "deviation": float(d[k]),
                       "lines_with_this_vertex": int(np.sum(rows == vertex)),
                       "error_charged_per_pair": float(d[k]) / len(d)}
                _log(args.out, rec)
                print(f"{kind}: shape {i:03d} line {k + 1} (cleaned vertex {vertex}): deviation {d[k]:.3f} "
                      f"sqrt(area); charges about {1000 * d[k] / len(d):.2f} (x 1/1000 sqrt(area)) to a pair "
                      f"with this shape", flush=True)
        if shapes:
            summary = {"check": kind, "summary": True, "shapes": len(shapes), "shape_list": shapes, "flagged": flagged,
                       "threshold": args.threshold, "median_deviation": float(np.median(typical)),
                       "per_shape_median_range": [min(typical), max(typical)]}
            _log(args.out, summary)
            print(f"{kind}: {flagged} lines above {args.threshold} sqrt(area) on {len(shapes)} shapes; median "
                  f"deviation {np.median(typical):.4f} (per-shape medians {min(typical):.4f}-{max(typical):.4f})",
                  flush=True)
    return 0


def _log(out: Path | None, record: dict) -> None:
    if out is not None:
        with open(out, "a") as f:
            f.write(json.dumps(record) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
