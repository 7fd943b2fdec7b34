"""Noisy resampled clouds: which step of the global orientation flips normals, and what the agreement filter does.

For each FAUST_r training shape, the ``resampled`` cloud of :mod:`point_clouds` (5000 random surface
points, seed 1000 + shape, Gaussian noise of 0.5 % of sqrt(area)) gets PCA normals signed by
the outside vote (``NORMAL_ORIENTATION = "outside"``), then the visibility votes and the dipole
step of :mod:`corrkit.orientation` one after the other. Flipped: the percentage of points whose
normal has a negative dot product with the mesh's vertex normal at the nearest original vertex.
For the outside-voted and the globally oriented signs, the surface Laplacian with the agreement
filter (dot >= 0) and without is built and its connected components counted.

    python benchmarks/point_cloud_noisy_orientation.py --shapes 0,1,7 \
        --out benchmarks/results/point_cloud_noisy_orientation.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def flipped(N: np.ndarray, truth: np.ndarray) -> float:
    """Percentage of rows of ``N`` pointing away from ``truth`` (negative dot product)."""
    return float(np.mean(np.einsum("nd,nd->n", N, truth) < 0) * 100)


def components(P: np.ndarray, N: np.ndarray, min_dot: float | None) -> int:
    """Connected components of the surface point-cloud Laplacian's graph with these normals."""
    import scipy.sparse.csgraph as csg

    from corrkit import pointcloud as pc

    W, _ = pc.surface_point_cloud_laplacian(P, N, min_dot=min_dot)
    return int(csg.connected_components(W != 0)[0])


def measure(i: int, noise: float) -> dict:
    """The record of training shape ``i``: flipped percentages per step, components with and without the filter."""
    from corrkit import orientation as o
    from corrkit import pointcloud as pc
    from corrkit.derive import resample_surface
    from corrkit.geometry import vertex_normals

    mesh = ic.load_shape(i)
    truth = vertex_normals(mesh.vertices, mesh.faces)
    P, near = resample_surface(mesh.vertices, mesh.faces, 5000, noise, seed=1000 + i)
    saved = pc.NORMAL_ORIENTATION
    try:
        pc.NORMAL_ORIENTATION = "outside"
        N0 = pc.estimate_normals(P)
    finally:
        pc.NORMAL_ORIENTATION = saved
    vote = o.visibility_votes(P, N0)
    Nv = N0 * np.where(vote < 0, -1.0, 1.0)[:, None]
    Ng = o.dipole_orient(P, Nv)  # = orient_globally(P, N0)
    cos = np.abs(np.einsum("nd,nd->n", N0, truth[near]))
    return {"shape": i, "noise": noise, "flipped_outside": flipped(N0, truth[near]),
            "flipped_visibility": flipped(Nv, truth[near]), "flipped_global": flipped(Ng, truth[near]),
            "flipped_dipole_from_outside": flipped(o.dipole_orient(P, N0), truth[near]),
            "seen_fraction": float(np.mean(vote != 0)), "pca_abs_cos_median": float(np.median(cos)),
            "components_outside_nodot": components(P, N0, None), "components_outside_dot0": components(P, N0, 0.0),
            "components_global_nodot": components(P, Ng, None), "components_global_dot0": components(P, Ng, 0.0)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,1,7", help="training shapes (0-79)")
    ap.add_argument("--noise", type=float, default=0.005, help="noise, a fraction of sqrt(area)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    shapes = [int(s) for s in args.shapes.split(",")]
    if any(s >= 80 for s in shapes):
        raise SystemExit("training shapes only (0-79)")
    for i in shapes:
        rec = measure(i, args.noise)
        with Path(args.out).open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
