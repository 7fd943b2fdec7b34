"""Round 16: the noise gate of the estimated normals on FAUST_r training clouds (no matching).

For each shape of ``--shapes`` (default: training 0-79), as a vertex cloud and as the resampled
cloud of ``benchmarks/point_clouds.py`` (5000 points, seed 1000 + shape, noise 0.5 % of
sqrt(area)): :func:`corrkit.orientation.local_fit_noise`, the neighbourhood the gate chooses, and
the median angle (degrees, unsigned) of the PCA directions of 6 and of 12 to the mesh's vertex
normal at the nearest vertex (the angle is the only ground truth here, for the report).

    python benchmarks/cloud16_gate_survey.py --out benchmarks/results/cloud16/gate_survey.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def median_angle(directions: np.ndarray, truth: np.ndarray) -> float:
    """Median unsigned angle in degrees between rows of two arrays of unit vectors."""
    dots = np.abs(np.einsum("nd,nd->n", directions, truth))
    return float(np.degrees(np.median(np.arccos(np.clip(dots, 0.0, 1.0)))))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default=",".join(str(i) for i in range(80)))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit import orientation as o
    from corrkit.derive import resample_surface, vertex_cloud
    from corrkit.geometry import vertex_normals

    out = Path(args.out)
    for i in (int(x) for x in args.shapes.split(",")):
        mesh = ic.load_shape(i)
        truth = vertex_normals(mesh.vertices, mesh.faces)
        clouds = {"vertices": (vertex_cloud(mesh.vertices), np.arange(mesh.n_vertices))}
        clouds["resampled"] = resample_surface(mesh.vertices, mesh.faces, 5000, 0.005, seed=1000 + i)
        for kind, (P, nearest) in clouds.items():
            ratio = o.local_fit_noise(P)
            rec = {"shape": i, "kind": kind, "noise": ratio,
                   "chosen": o.CLEAN_NEIGHBOURS if ratio <= o.NOISE_GATE else o.NOISY_NEIGHBOURS,
                   "angle6": median_angle(o._pca(P, 6)[1], truth[nearest]),
                   "angle12": median_angle(o._pca(P, 12)[1], truth[nearest])}
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{i:3d} {kind:9s} noise {ratio:.3f} -> {rec['chosen']:2d}  angle 6 {rec['angle6']:.1f}  "
                  f"12 {rec['angle12']:.1f}", flush=True)


if __name__ == "__main__":
    main()
