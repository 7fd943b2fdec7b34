"""Landmark geodesics on FAUST_r vertex clouds: the heat method against Dijkstra on neighbour graphs.

IFM's landmark term needs geodesic distances from the landmarks. On a point cloud corrkit uses the
heat method on the point-cloud Laplacian (``corrkit.pointcloud.PointCloudGeodesics``). This study
measures, per training shape, the mean relative error of the distances from the 5 landmarks of a
training pair against the mesh's own (heat-method) geodesics: ``mean |d - d_mesh| / mean d_mesh``.

Methods: ``heat`` (the product), ``dijkstra_lap`` (Dijkstra over the Laplacian's edges, Euclidean
lengths), ``dijkstra_knn12`` (over the 12 nearest surface neighbours), ``heat_given`` (the heat
method on the cloud with the mesh's normals given, as a file's normals: its Laplacian then drops
neighbours whose normals disagree).

    python benchmarks/point_cloud_geodesics_study.py --shapes 0,7,14,57,66,67 \
        --out benchmarks/results/point_cloud_geodesics_study.jsonl
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def graph_distances(P: np.ndarray, rows: np.ndarray, cols: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Dijkstra distances ``(len(sources), n)`` over the undirected edges ``rows``-``cols``."""
    from scipy.sparse.csgraph import dijkstra

    n = len(P)
    w = np.linalg.norm(P[rows] - P[cols], axis=1)
    G = sp.coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    return dijkstra(G, directed=False, indices=sources)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,7,14,57,66,67")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from corrkit import pointcloud as pc
    from corrkit.derive import vertex_cloud
    from corrkit.geodesics import all_pairs_geodesics
    from corrkit.shape import Shape

    pairs = ic.train_pairs(20)
    for s in map(int, args.shapes.split(",")):
        mesh = ic.load_shape(s)
        partner = next((j for i, j in pairs if i == s), next((i for i, j in pairs if j == s), (s + 1) % 80))
        lm = ic.landmarks(s, partner)[:, 0] if (s, partner) in pairs else ic.landmarks(partner, s)[:, 1]
        D = all_pairs_geodesics(mesh)[lm].astype(np.float64)
        shape = Shape(vertex_cloud(mesh.vertices), None, f"cloud_{s}")
        P, N = shape.vertices, shape.normals
        W, A = shape.laplacian
        out = {"heat": pc.PointCloudGeodesics(P, N, W, A).distances(lm)}
        Wc = sp.triu(sp.csr_matrix(W), 1).tocoo()
        on = Wc.data != 0
        out["dijkstra_lap"] = graph_distances(P, Wc.row[on], Wc.col[on], lm)
        _, idx, keep = pc.surface_neighbours(P, N, 12)
        r = np.repeat(np.arange(len(P)), 12)[keep.ravel()]
        out["dijkstra_knn12"] = graph_distances(P, r, idx.ravel()[keep.ravel()], lm)
        from corrkit.geometry import vertex_normals

        given = Shape(vertex_cloud(mesh.vertices), None, f"cloud_n_{s}",
                      normals=vertex_normals(mesh.vertices, mesh.faces))
        out["heat_given"] = pc.PointCloudGeodesics(given.vertices, given.normals, *given.laplacian).distances(lm)
        for name, d in out.items():
            d = np.where(np.isfinite(d), d, D.max())
            rec = {"shape": s, "method": name, "rel_error": float(np.abs(d - D).mean() / D.mean()),
                   "scale": float(np.median(d[D > 0] / D[D > 0]))}
            ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
