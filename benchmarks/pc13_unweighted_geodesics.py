"""Study (round 13, training): the agreement weights for the eigenbasis only, or for the geodesics only.

With ``AGREEMENT_WEIGHTS`` every heat geodesic on a vertex cloud (IFM's landmark term, the error
colours, evaluation on clouds) runs on the weighted Laplacian, and their error against the mesh's
geodesics grows (benchmarks/results/pc13/landmark_geodesics_weights.jsonl against pc12's). This
variant gives :func:`corrkit.geodesics.geodesic_solver` on point clouds with estimated normals
the Laplacian with the other setting: with ``--agreement-weights on`` (the default) the eigenbasis is
weighted and the geodesics are not; with ``--agreement-weights off``, the other way round. It takes
benchmarks/point_clouds.py's arguments; records get ``"geodesics": "unweighted"`` or ``"weighted"``.

    python benchmarks/pc13_unweighted_geodesics.py --only 50-67,... --variants vertices --partial off \
        --out benchmarks/results/pc13/train_vertices_unweighted_geodesics.jsonl
    python benchmarks/pc13_unweighted_geodesics.py --only 50-67,... --variants vertices --partial off \
        --agreement-weights off --out benchmarks/results/pc13/train_vertices_weighted_geodesics_only.jsonl
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import point_clouds as pc  # noqa: E402


def use_other_geodesics() -> None:
    """Patch :func:`corrkit.geodesics.geodesic_solver`: clouds with estimated normals get the
    Laplacian with the weights set the other way from ``AGREEMENT_WEIGHTS`` (built once per shape)."""
    from corrkit import geodesics, pointcloud

    original = geodesics.geodesic_solver
    built: dict[int, tuple] = {}

    def solver(shape_or_V_F, t_factor: float = 1.0, boundary: str = "neumann", for_matching: bool = False):
        # every geodesic, the matching's (for_matching) and the reported ones alike, as in round 13's runs
        shape = shape_or_V_F if hasattr(shape_or_V_F, "is_point_cloud") else None
        if shape is None or not shape.is_point_cloud or shape._given_normals is not None:
            return original(shape_or_V_F, t_factor=t_factor, boundary=boundary, for_matching=for_matching)
        if id(shape) not in built:
            built[id(shape)] = (shape, pointcloud.surface_point_cloud_laplacian(
                shape.vertices, shape.normals, min_dot=pointcloud.ESTIMATED_NORMAL_AGREEMENT,
                max_cut=pointcloud.MAX_AGREEMENT_CUT, weights=not pointcloud.AGREEMENT_WEIGHTS))
        return pointcloud.PointCloudGeodesics(shape.vertices, shape.normals, *built[id(shape)][1],
                                              t_factor=t_factor)

    geodesics.geodesic_solver = solver
    run_pair = pc.run_pair

    def tagged(*args, **kwargs):
        rec = run_pair(*args, **kwargs)
        from corrkit import pointcloud

        rec["geodesics"] = "unweighted" if pointcloud.AGREEMENT_WEIGHTS else "weighted"
        return rec

    pc.run_pair = tagged


if __name__ == "__main__":
    if "--agreement-weights" in sys.argv:  # point_clouds.main sets it too; the patch reads it per shape
        from corrkit import pointcloud

        pointcloud.AGREEMENT_WEIGHTS = sys.argv[sys.argv.index("--agreement-weights") + 1] == "on"
    use_other_geodesics()
    pc.main()
