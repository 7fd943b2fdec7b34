"""Units benchmark: FAUST_r pairs matched with one shape rescaled (and optionally moved rigidly).

For every pair and factor the target's coordinates are multiplied by the factor (``--motion``
also rotates and translates it) and the pair is matched with the defaults (``fmap`` initial
map without landmarks, then each refiner with its default parameters). The error is the mean
geodesic error on the unmodified source, in units of sqrt(source area) x 1e-3, so it does not
depend on the factor: a matcher that ignores units gives the same figure for every factor.

    python benchmarks/units.py --pairs 0-1,2-3,10-11 --factors 1,1000 --refiners zoomout,ifm
    python benchmarks/units.py --pairs 80-81 --factors 1,1000 --json /tmp/units.json

Parameters are chosen on training shapes (0-79); the test pair 80-81 appears only because
issue 11 reports it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from corrkit.datasets import load_dataset  # noqa: E402
from corrkit.evaluation import mean_geodesic_error  # noqa: E402
from corrkit.geodesics import all_pairs_geodesics  # noqa: E402
from corrkit.pipeline import run_match  # noqa: E402
from corrkit.shape import Shape  # noqa: E402


def rigid_motion(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A fixed rotation (from a seeded random orthogonal matrix, det +1) and a translation."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q, rng.normal(size=3) * 5.0


def transformed(shape: Shape, factor: float, motion: bool) -> Shape:
    """A copy of ``shape`` with coordinates x factor (then rotated and translated with ``motion``)."""
    V = shape.vertices * factor
    if motion:
        R, t = rigid_motion()
        V = V @ R.T + t * factor
    return Shape(V, shape.faces, f"{shape.name}_x{factor:g}", clean_to_file=shape.clean_to_file,
                 file_to_clean=shape.file_to_clean)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per (pair, refiner, factor)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pairs", default="0-1,2-3,10-11,20-21,40-41",
                   help="comma-separated SOURCE-TARGET shape numbers (training shapes 0-79)")
    p.add_argument("--factors", default="1,0.001,1000", help="comma-separated scale factors of the target")
    p.add_argument("--refiners", default="zoomout,ifm")
    p.add_argument("--motion", action="store_true", help="also rotate and translate the target")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    data = load_dataset("faust_r")
    names = {data.number(n): n for n in data.names()}
    rows = []
    for pair in args.pairs.split(","):
        a, b = (int(x) for x in pair.split("-"))
        src, tgt = data.load(names[a]), data.load(names[b])
        gs, gt = data.ground_truth(names[a], names[b], shapes=(src, tgt))
        D = all_pairs_geodesics(src)
        for refiner in args.refiners.split(","):
            for factor in (float(f) for f in args.factors.split(",")):
                target = transformed(tgt, factor, args.motion)
                source = Shape(src.vertices, src.faces, src.name)
                t = time.perf_counter()
                res = run_match(source, target, refiner=refiner, threads=args.threads)
                err = 1e3 * mean_geodesic_error(res.p2p, gs, gt, distances=D, area=src.area)
                cover = len(np.unique(res.p2p)) / src.n_vertices
                row = {"pair": pair, "refiner": refiner, "factor": factor, "motion": args.motion,
                       "error_1e3": round(err, 2), "coverage": round(cover, 3),
                       "seconds": round(time.perf_counter() - t, 1)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
