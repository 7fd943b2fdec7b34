"""On which resampled training clouds do the agreement weights apply? (round 13, training)

The weights apply only where the agreement guard keeps the normal-agreement filter
(:func:`corrkit.pointcloud.surface_point_cloud_laplacian`). For each shape of the 12 training pairs
``train:12`` of benchmarks/point_clouds.py, resampled as there (5000 samples, sigma = 0.5 %, seed
1000 + shape), the product's Laplacian with ``AGREEMENT_WEIGHTS`` on and off: ``weighted`` is
whether they differ (the filter was kept), ``max_change`` the largest entry of their difference.

    python benchmarks/pc13_resampled_guard.py > benchmarks/results/pc13/resampled_guard_train12.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def main() -> None:
    from corrkit import pointcloud as pc
    from corrkit.derive import resample_surface
    from corrkit.shape import Shape

    shapes = sorted({s for pair in ic.train_pairs(12) for s in pair})
    for i in shapes:
        mesh = ic.load_shape(i)
        P, _ = resample_surface(mesh.vertices, mesh.faces, 5000, 0.005, seed=1000 + i)
        normals = Shape(P, None, f"resampled_{i:03d}").normals
        out = {}
        for on in (False, True):
            pc.AGREEMENT_WEIGHTS = on
            out[on] = pc.shape_point_cloud_laplacian(P, normals)[0]
        change = float(abs(out[True] - out[False]).max())
        print(json.dumps({"shape": i, "weighted": change > 0, "max_change": change}), flush=True)


if __name__ == "__main__":
    main()
