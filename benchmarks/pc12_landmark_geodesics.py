"""Do the heat geodesics of IFM's landmark term shortcut on vertex clouds whose limbs touch? (round 12)

For each shape, the distances from its 5 landmark vertices (benchmarks/ifm_common.py) to every
point, as IFM's landmark term computes them on the shape's vertex cloud
(:func:`corrkit.constraints.landmark_distances`: the heat method on the cloud's Laplacian), against
the mesh geodesics of the evaluation (its all-pairs cache: the heat method on the mesh). Per
shape: the mean relative error
``mean |d_cloud - d_mesh| / mean d_mesh``, and the share of (landmark, point) distances the cloud
makes shorter than 0.7 x the mesh's (a shortcut) or longer than 1.3 x (unreachable points count
as longer; ``unreachable`` is their share, left out of the relative error). The same on the mesh
(IFM's landmark term on the mesh; near zero by construction) is a check.

    python benchmarks/pc12_landmark_geodesics.py --shapes 50,67,57,14,66,76,23,36,42,52 \
        --out benchmarks/results/pc12/landmark_geodesics.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def compare(i: int, evaluator) -> dict:
    """The record of shape ``i``: errors of the cloud's and the mesh's heat distances from its landmarks."""
    from corrkit.constraints import landmark_distances
    from corrkit.derive import vertex_cloud
    from corrkit.shape import Shape

    mesh = ic.load_shape(i)
    lm = ic.gt_rows(i)[list(ic.LANDMARK_ROWS)]
    exact = evaluator.distances(i)[lm]
    rec: dict = {"shape": i}
    for kind, shape in (("cloud", Shape(vertex_cloud(mesh.vertices), None, f"v{i}")),
                        ("mesh", Shape(mesh.vertices, mesh.faces, f"m{i}"))):
        d = landmark_distances(shape, lm)  # in the file's units, as the evaluation's
        far = exact > 0.05 * exact.max()  # relative errors near the landmark itself mean nothing
        ratio = d[far] / exact[far]
        finite = np.isfinite(d)  # a piece the cloud's graph cut off is unreachable
        rec[kind] = {"rel_error": float(np.abs(d - exact)[finite].mean() / exact[finite].mean()),
                     "short": float((ratio < 0.7).mean()), "long": float((ratio > 1.3).mean()),
                     "unreachable": float((~finite).mean())}
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", required=True, help="comma-separated shape numbers (training: 0-79)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    evaluator = ic.Evaluator()
    for s in args.shapes.split(","):
        rec = compare(int(s), evaluator)
        with Path(args.out).open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        c, m = rec["cloud"], rec["mesh"]
        print(f"{rec['shape']:03d} cloud rel {c['rel_error']:.3f} short {c['short']:.3f} long {c['long']:.3f} "
              f"unreachable {c['unreachable']:.3f} | "
              f"mesh rel {m['rel_error']:.3f} short {m['short']:.3f}", flush=True)


if __name__ == "__main__":
    main()
