"""Contacts in point clouds: which neighbourhood construction keeps touching body parts apart.

For FAUST_r vertex clouds (``--shapes``; the pose-7 shapes 7, 57, 67 touch themselves, 0 does
not), each variant's Laplacian is compared with the mesh's cotangent Laplacian:

- ``ratio``: mean of the first ten non-zero eigenvalues, cloud over mesh (both unit area);
- ``shortcuts``: edges of the Laplacian's graph whose mesh geodesic is over 3x their length;
- ``edges``: all its edges.

Variants (``--variants``): ``package`` (all 30 nearest), ``tilt`` (the surface neighbourhoods, the
default), ``layer`` (``tilt`` plus a robust local quadric fit that drops neighbours off the
point's own layer, :func:`layer_neighbours`), ``mutual`` (``tilt``, kept both ways),
``mesh_normals`` (``tilt`` with the mesh's normals, an oracle), ``ball_pivoting`` (Open3D's
ball-pivoting surface, radii 0.6-2 spacings), and the others in :func:`variant_keep`.

    python benchmarks/point_cloud_contacts.py --shapes 0,7,57,67 --out benchmarks/results/point_cloud_contacts.jsonl
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from point_cloud_laplacian_speed import soup_laplacian  # noqa: E402


def spectrum(W, A, area: float, count: int = 10) -> np.ndarray:
    """The first ``count`` non-zero eigenvalues, scaled to unit area."""
    ev = np.sort(sla.eigsh(sp.csr_matrix(W), count + 1, sp.csr_matrix(A), sigma=-1e-4)[0])
    return ev[1:] * area


def laplacian_from_keep(P, N, idx, keep):
    """The surface Laplacian on the neighbourhoods ``keep`` (n, k) of ``idx``."""
    from corrkit.geometry import tangent_frames
    from corrkit.local_delaunay import local_delaunay_faces

    t1, t2 = tangent_frames(N)
    D = P[idx] - P[:, None, :]
    uv = np.stack([np.einsum("nkd,nd->nk", D, t1), np.einsum("nkd,nd->nk", D, t2)], -1)
    rows, a, b = local_delaunay_faces(uv, keep)
    return soup_laplacian(P, np.stack([rows, idx[rows, a], idx[rows, b]], 1))


def layer_neighbours(P: np.ndarray, normals: np.ndarray, idx: np.ndarray, keep: np.ndarray,
                     tau: float | None = None, iterations: int = 6) -> np.ndarray:
    """Which neighbours ``idx (n, k)`` lie on their point's own layer of the surface, ``(n, k)`` bool.

    Around each point, a quadric height function over its tangent plane, through the point, is
    fitted robustly (Cauchy-weighted least squares) to the neighbours ``keep`` marks. Where two
    parts of the surface touch, the other part lies off that quadric by the gap between them,
    while the point's own layer lies on it. A neighbour counts as on the layer when its residual
    is at most ``tau`` (default 0.2) times the point's mean spacing, or four times
    the cloud's typical residual (noise), whichever is larger.
    """
    P = np.asarray(P, dtype=np.float64)
    tau = 0.2 if tau is None else float(tau)
    from corrkit.geometry import tangent_frames

    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64))
    N = np.asarray(normals, dtype=np.float64)
    N = N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    D = P[idx] - P[:, None, :]
    r = np.linalg.norm(D, axis=2)
    h = np.maximum(r[:, :6].mean(axis=1), 1e-300)[:, None]
    u, v = np.einsum("nkd,nd->nk", D, t1) / h, np.einsum("nkd,nd->nk", D, t2) / h
    z = np.einsum("nkd,nd->nk", D, N) / h
    X = np.stack([u * u, u * v, v * v, u, v], axis=-1)  # (n, k, 5): through the point itself
    w0 = keep * np.exp(-((r / h) / 3.0) ** 2)
    w = w0.copy()
    for _ in range(iterations):
        XW = X * w[..., None]
        lhs = np.einsum("nki,nkj->nij", XW, X) + 1e-6 * np.eye(5)
        beta = np.linalg.solve(lhs, np.einsum("nki,nk->ni", XW, z)[..., None])[..., 0]
        res = z - np.einsum("nki,ni->nk", X, beta)
        w = w0 / (1.0 + (res / 0.1) ** 2)  # Cauchy weights: the other layer, 0.2+ spacings off, counts little
    near = keep[:, :6]
    noise = 1.4826 * float(np.median(np.abs(res[:, :6][near]))) if near.any() else 0.0
    return np.abs(res) <= max(tau, 4.0 * noise)


def graph_consistent(P, N, idx, keep, g: int, c: float, chunk: int = 500) -> np.ndarray:
    """Neighbours ``j`` of ``i`` (``idx``, ``keep``) whose shortest path in the graph of the ``g``
    nearest surface neighbours is at most ``c`` times ``|p_i - p_j|``."""
    from scipy.sparse.csgraph import dijkstra

    from corrkit import pointcloud as pc

    n, k = idx.shape
    d_g, idx_g, keep_g = pc.surface_neighbours(P, N, g)
    r = np.repeat(np.arange(n), g)[keep_g.ravel()]
    G = sp.coo_matrix((d_g.ravel()[keep_g.ravel()], (r, idx_g.ravel()[keep_g.ravel()])), shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    dist = np.linalg.norm(P[idx] - P[:, None, :], axis=2)
    limit = c * float(dist.max())
    ok = np.zeros((n, k), dtype=bool)
    for s0 in range(0, n, chunk):
        rows = np.arange(s0, min(n, s0 + chunk))
        Dg = dijkstra(G, directed=False, indices=rows, limit=limit)
        ok[rows] = Dg[np.arange(len(rows))[:, None], idx[rows]] <= c * dist[rows]
    return ok


def enclosed_both_ways(P, N, reach: float = 3.0) -> np.ndarray:
    """Points whose normal line is inside the closed surface at ``reach`` spacings on both sides
    (as :func:`corrkit.pointcloud.exterior_votes` probes): where two parts touch, or thick folds."""
    from scipy import ndimage

    from corrkit import pointcloud as pc

    h = pc.mean_spacing(P)
    pad = (reach + 4.0) * h
    lo = P.min(axis=0) - pad
    dims = np.ceil((P.max(axis=0) + pad - lo) / h).astype(np.int64) + 1
    occ = np.zeros(tuple(dims), dtype=bool)
    occ[tuple(np.floor((P - lo) / h).astype(np.int64).T)] = True
    occ = ndimage.binary_dilation(occ, iterations=2)
    labels, _ = ndimage.label(~occ)
    outside = labels == labels[0, 0, 0]

    def out(Q):
        return outside[tuple(np.clip(np.floor((Q - lo) / h).astype(np.int64), 0, dims - 1).T)]

    return ~out(P + reach * h * N) & ~out(P - reach * h * N)


def max_gap(P, N, idx, keep) -> np.ndarray:
    """Per point, the widest angle (radians) between consecutive ``keep`` neighbours about it in
    its tangent plane (2 pi with fewer than two)."""
    from corrkit.geometry import tangent_frames

    t1, t2 = tangent_frames(N)
    D = P[idx] - P[:, None, :]
    ang = np.where(keep, np.arctan2(np.einsum("nkd,nd->nk", D, t2), np.einsum("nkd,nd->nk", D, t1)), np.inf)
    ang = np.sort(ang, axis=1)
    cnt = keep.sum(axis=1)
    k = idx.shape[1]
    cols = np.arange(k)[None, :]
    nxt = np.where(cols < (cnt - 1)[:, None], np.roll(ang, -1, axis=1), ang[:, :1] + 2 * np.pi)
    gap = np.where(cols < cnt[:, None], nxt - ang, -np.inf)
    return np.where(cnt >= 2, gap.max(axis=1), 2 * np.pi)


def ball_pivoting_laplacian(P, N, radii=(0.6, 1.0, 1.5, 2.0)):
    """The robust Laplacian of Open3D's ball-pivoting surface (radii in mean spacings)."""
    import open3d as o3d

    from corrkit import pointcloud as pc

    h = pc.mean_spacing(P)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    cloud.normals = o3d.utility.Vector3dVector(N)
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(
        cloud, o3d.utility.DoubleVector([r * h for r in radii]))
    return pc.robust_mesh_laplacian(P, np.asarray(mesh.triangles))


def layer_oriented_normals(P):
    """:func:`corrkit.pointcloud.estimate_normals` with its sign propagation over neighbours on
    the same layer (:func:`layer_neighbours`) instead of all surface ones."""
    from corrkit import pointcloud as pc

    plain = pc.surface_neighbours

    def layered(P_, N_, k_, max_tilt=None):
        dist, idx, keep = plain(P_, N_, k_, max_tilt)
        return dist, idx, keep & layer_neighbours(P_, N_, idx, keep)

    pc.surface_neighbours = layered
    try:
        return pc.estimate_normals(P)
    finally:
        pc.surface_neighbours = plain


def variant_keep(name: str, P, N, N_mesh):
    from corrkit import pointcloud as pc

    k = pc.POINT_CLOUD_NEIGHBORS
    if name == "package":
        _, idx = pc.knn(P, k)
        return N, idx, np.ones(idx.shape, bool)
    if name == "mesh_normals":
        _, idx, keep = pc.surface_neighbours(P, N_mesh, k)
        return N_mesh, idx, keep
    if name.startswith("dot_mesh"):  # the meshes' oriented normals must agree ("dot_mesh<min dot>")
        _, idx, keep = pc.surface_neighbours(P, N_mesh, k)
        t = float(name[8:]) if len(name) > 8 else 0.5
        return N_mesh, idx, keep & (np.einsum("nd,nkd->nk", N_mesh, N_mesh[idx]) >= t)
    if name.startswith("dotgap"):  # the normal-agreement filter, per point only where it leaves
        # the one ring closed (largest angular gap under "dotgap<deg>"), else the tilt filter alone
        _, idx, keep = pc.surface_neighbours(P, N, k)
        agree = keep & (np.einsum("nd,nkd->nk", N, N[idx]) >= 0.5)
        ok = max_gap(P, N, idx, agree) < np.radians(float(name[6:]))
        return N, idx, np.where(ok[:, None], agree, keep)
    if name.startswith("dotest"):  # the estimated normals must agree: "dotest<min dot>"
        _, idx, keep = pc.surface_neighbours(P, N, k)
        return N, idx, keep & (np.einsum("nd,nkd->nk", N, N[idx]) >= float(name[6:]))
    if name.startswith("dot"):  # oriented normals must agree ("dot_layer": oriented on layers)
        Nd = layer_oriented_normals(P) if name == "dot_layer" else N
        _, idx, keep = pc.surface_neighbours(P, Nd, k)
        return Nd, idx, keep & (np.einsum("nd,nkd->nk", Nd, Nd[idx]) >= 0.5)
    _, idx, keep = pc.surface_neighbours(P, N, k)
    if name == "tilt":
        return N, idx, keep
    if name.startswith("tilt"):  # fewer neighbours: "tilt<k>"
        _, idx, keep = pc.surface_neighbours(P, N, int(name[4:]))
        return N, idx, keep
    if name == "mutual":
        n = len(P)
        G = sp.csr_matrix((keep.ravel().astype(float), (np.repeat(np.arange(n), k), idx.ravel())), shape=(n, n))
        both = np.asarray(G.multiply(G.T)[np.repeat(np.arange(n), k), idx.ravel()]).reshape(idx.shape) > 0
        return N, idx, keep & both
    if name.startswith("contact"):  # "contact<r>_<tilt>": near enclosed points, r nearest, tilt
        r, t = name[7:].split("_")
        _, _, strict = pc.surface_neighbours(P, N, k, float(t))
        near = enclosed_both_ways(P, N)
        near = near | (near[idx[:, :6]].sum(axis=1) >= 2)
        strict &= np.arange(k)[None, :] < int(r)
        both = near[:, None] | near[idx]
        return N, idx, np.where(both, keep & strict, keep)
    if name.startswith("graph"):  # graph-geodesic consistency: "graph<k>_<c>"
        g, c = name[5:].split("_")
        return N, idx, keep & graph_consistent(P, N, idx, keep, int(g), float(c))
    if name.startswith("layer"):
        tau = float(name[5:]) if len(name) > 5 else None
        return N, idx, keep & layer_neighbours(P, N, idx, keep, tau)
    raise ValueError(name)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,7,57,67")
    ap.add_argument("--variants", default="package,tilt,layer,mutual,mesh_normals")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from corrkit.derive import vertex_cloud
    from corrkit.geodesics import all_pairs_geodesics
    from corrkit.geometry import cotan_laplacian, vertex_normals
    from corrkit.pointcloud import estimate_normals

    for s in map(int, args.shapes.split(",")):
        mesh = ic.load_shape(s)
        V, F = mesh.vertices, mesh.faces
        ref = spectrum(*cotan_laplacian(V, F), mesh.area)
        D = all_pairs_geodesics(mesh)
        P = vertex_cloud(V)
        N, N_mesh = estimate_normals(P), vertex_normals(V, F)
        N_mesh /= np.linalg.norm(N_mesh, axis=1, keepdims=True)
        for name in args.variants.split(","):
            if name == "ball_pivoting":
                Nv, keep = N, np.ones((1, 1), bool)
                W, A = ball_pivoting_laplacian(P, N)
            else:
                Nv, idx, keep = variant_keep(name, P, N, N_mesh)
                W, A = laplacian_from_keep(P, Nv, idx, keep) if name != "package" else \
                    __import__("corrkit.pointcloud", fromlist=["x"]).point_cloud_laplacian(P)
            Wc = sp.triu(sp.csr_matrix(W), 1).tocoo()
            on = Wc.data != 0
            r, c = Wc.row[on], Wc.col[on]
            short = D[r, c] > 3 * np.linalg.norm(P[r] - P[c], axis=1)
            rec = {"shape": s, "variant": name, "flipped": float(np.mean((Nv * N_mesh).sum(1) < 0)),
                   "ratio": float(np.mean(spectrum(W, A, mesh.area) / ref)),
                   "shortcuts": int(short.sum()), "edges": int(len(r)),
                   "kept": float(keep.mean()), "area_ratio": float(A.diagonal().sum() / mesh.area)}
            ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
