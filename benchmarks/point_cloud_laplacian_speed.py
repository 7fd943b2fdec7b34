"""The surface point-cloud Laplacian: all local triangulations at once against one Qhull call per point.

For each shape, builds ``corrkit.pointcloud.surface_point_cloud_laplacian`` (vectorised one rings,
``corrkit.local_delaunay``) and the reference below (the loop the product used before), checks that
the two matrices agree, and times both, and the ``robust-laplacian`` package's construction, in
one run (one thread). Shapes: FAUST_r vertex clouds (``--shapes``) and a random sphere.

    python benchmarks/point_cloud_laplacian_speed.py --shapes 0,7,57 \
        --out benchmarks/results/point_cloud_laplacian_speed.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))


def loop_faces(P: np.ndarray, N: np.ndarray, k: int | None = None, max_tilt: float | None = None) -> np.ndarray:
    """The reference: every point's one-ring triangles, one ``scipy.spatial.Delaunay`` call per point."""
    from scipy.spatial import Delaunay, QhullError

    from corrkit import pointcloud as pc
    from corrkit.geometry import tangent_frames

    P = np.ascontiguousarray(P, dtype=np.float64)
    k = pc.POINT_CLOUD_NEIGHBORS if k is None else k
    _, idx, keep = pc.surface_neighbours(P, N, min(k, len(P) - 1), max_tilt)
    t1, t2 = tangent_frames(np.asarray(N, dtype=np.float64))
    faces = []
    for i in range(len(P)):
        ring = idx[i][keep[i]]
        if len(ring) < 2:
            continue
        D = P[ring] - P[i]
        uv = np.concatenate([[[0.0, 0.0]], np.stack([D @ t1[i], D @ t2[i]], axis=1)])
        try:
            tri = Delaunay(uv).simplices
        except QhullError:
            continue
        tri = tri[(tri == 0).any(axis=1)]
        faces.append(np.concatenate([[i], ring])[tri])
    return np.concatenate(faces)


def soup_laplacian(P: np.ndarray, faces: np.ndarray):
    """The Laplacian of a soup of one-ring triangles, as the product assembles it."""
    from corrkit import pointcloud as pc

    L, M = pc._robust().mesh_laplacian(np.ascontiguousarray(P, dtype=np.float64),
                                       np.ascontiguousarray(faces, dtype=np.int64), float(pc.MOLLIFY_FACTOR))
    return pc._as_corrkit(L / 3.0, M / 3.0)


def loop_laplacian(P: np.ndarray, N: np.ndarray, k: int | None = None, max_tilt: float | None = None):
    """The surface Laplacian as the product built it before: :func:`loop_faces`, then the soup."""
    return soup_laplacian(P, loop_faces(P, N, k, max_tilt))


def canonical(faces: np.ndarray) -> np.ndarray:
    """Triangles with sorted corners, in lexicographic order (a soup's order-free form)."""
    F = np.sort(faces, axis=1)
    return F[np.lexsort(F.T[::-1])]


def compare(name: str, P: np.ndarray, N: np.ndarray) -> dict:
    """Both constructions (and the package's) on one cloud: times and the largest differences."""
    from corrkit import pointcloud as pc

    t = time.perf_counter()
    W, A = pc.surface_point_cloud_laplacian(P, N)
    t_vec = time.perf_counter() - t
    t = time.perf_counter()
    W0, A0 = loop_laplacian(P, N)
    t_loop = time.perf_counter() - t
    t = time.perf_counter()
    pc.point_cloud_laplacian(P)
    t_pkg = time.perf_counter() - t
    import scipy.sparse.linalg as sla

    from corrkit.geometry import tangent_frames
    from corrkit.local_delaunay import local_delaunay_faces

    dW = abs(W - W0).max() / abs(W0).max()
    dA = np.abs(A.diagonal() - A0.diagonal()).max() / A0.diagonal().max()
    ev = np.sort(sla.eigsh(W, 20, A, sigma=-1e-4)[0])[1:]
    ev0 = np.sort(sla.eigsh(W0, 20, A0, sigma=-1e-4)[0])[1:]
    # The two soups hold the same triangles in another order; the package's intrinsic Delaunay
    # flips depend on the order, so compare the triangles, and the matrices of one order.
    _, idx, keep = pc.surface_neighbours(P, N, pc.POINT_CLOUD_NEIGHBORS)
    t1, t2 = tangent_frames(N)
    D = P[idx] - P[:, None, :]
    uv = np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], -1)
    rows, a, b = local_delaunay_faces(uv, keep)
    F_vec, F_loop = canonical(np.stack([rows, idx[rows, a], idx[rows, b]], 1)), canonical(loop_faces(P, N))
    same = F_vec.shape == F_loop.shape and bool((F_vec == F_loop).all())
    Wc, Ac = soup_laplacian(P, F_vec)
    Wc0, Ac0 = soup_laplacian(P, F_loop)
    return {"same_triangles": same, "triangles": [len(F_vec), len(F_loop)],
            "max_rel_diff_W_same_order": float(abs(Wc - Wc0).max() / abs(Wc0).max()),
            "max_rel_eig_diff_20": float(np.abs(ev / ev0 - 1).max()),
            "shape": name, "n": len(P), "vectorised_s": t_vec, "loop_s": t_loop,
            "package_s": t_pkg,
            "loop_over_vectorised": t_loop / t_vec, "vectorised_over_package": t_vec / t_pkg,
            "max_rel_diff_W": float(dW), "max_rel_diff_A": float(dA),
            "nnz": [int(sp.csr_matrix(W).nnz), int(sp.csr_matrix(W0).nnz)]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,7,57")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from corrkit.derive import vertex_cloud
    from corrkit.pointcloud import estimate_normals
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    clouds = []
    rng = np.random.default_rng(0)
    S = rng.normal(size=(5000, 3))
    clouds.append(("random sphere 5000", S / np.linalg.norm(S, axis=1, keepdims=True)))
    if args.shapes:
        import ifm_common as ic

        for i in map(int, args.shapes.split(",")):
            clouds.append((f"FAUST_r {i:03d} vertices", vertex_cloud(ic.load_shape(i).vertices)))
    for name, P in clouds:
        rec = compare(name, P, estimate_normals(P))
        ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
