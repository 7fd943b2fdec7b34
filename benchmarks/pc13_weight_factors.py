"""How much the agreement weights take off a vertex cloud's Laplacian edges (round 13, training).

For every 4th training shape (0, 4, ..., 76), the product's vertex-cloud Laplacian without the
weights (``AGREEMENT_WEIGHTS = False``) and the same matrix through
:func:`corrkit.pointcloud.agreement_weighted` (vertex clouds keep the agreement filter, so this is
the product's weighted matrix): the number of connected pieces of each, and the distribution of
the off-diagonal factors (mean, 5th percentile, share under 0.5, share exactly 0).

    python benchmarks/pc13_weight_factors.py > benchmarks/results/pc13/weight_factors_vertices.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def main() -> None:
    from corrkit import pointcloud as pc
    from corrkit.derive import vertex_cloud
    from corrkit.shape import Shape

    pc.AGREEMENT_WEIGHTS = False
    for i in range(0, 80, 4):
        mesh = ic.load_shape(i)
        shape = Shape(vertex_cloud(mesh.vertices), None, f"v{i}")
        W0, _ = shape.laplacian
        W1 = pc.agreement_weighted(W0, shape.vertices, shape.normals)
        C = W0.tocoo()
        off = C.row != C.col
        f = W1[C.row[off], C.col[off]].A1 / C.data[off]
        rec = {"shape": i, "pieces0": int(pc._piece_sizes(W0).size), "pieces1": int(pc._piece_sizes(W1).size),
               "factor_mean": float(f.mean()), "factor_p5": float(np.percentile(f, 5)),
               "below_half": float((f < 0.5).mean()), "zero": float((f == 0).mean())}
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
