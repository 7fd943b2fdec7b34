"""Globally consistent normal orientation for point clouds without normals: which method.

Measured on FAUST_r vertex clouds (training shapes only): the fraction of points whose oriented
normal disagrees in sign with the mesh's vertex normal (``flipped``), overall and on the points
near a contact (``flipped_contact``: points with a neighbour among their 30 nearest whose mesh
geodesic is over 3x their distance). Shapes 7, 57 and 67 have body parts that touch.

Methods (``--methods``):

- ``current``: :func:`corrkit.pointcloud.estimate_normals` as it was (tree over surface
  neighbours, then the voxel outside vote; ``NORMAL_ORIENTATION = "outside"``);
- ``wn<eps>``: generalized winding numbers of the oriented cloud (Barill et al. 2018, through
  libigl's ``fast_winding_number``), iterated from ``current``: a normal is flipped where the
  winding number at ``p + eps h n`` exceeds that at ``p - eps h n`` (``h`` the mean spacing);
- ``wnreg``: signs that bring the winding number of the other points at each point closest to
  1/2 (:func:`winding_orient`, dense, from ``current``);
- ``dipole``: the dipole consistency of :func:`corrkit.orientation.dipole_orient` (the gradient
  of the winding-number field of the other points, near field of the 30 nearest), from
  ``current``; ``dipole_spectral``: the same from the relaxed (eigenvector) solution instead;
  ``dipole<k>``: with ``k`` neighbours;
- ``visibility``: multi-view visibility voting (Open3D ``hidden_point_removal`` from 64 views on a
  sphere around the cloud), sign of ``n . (camera - p)``; points seen by no view keep the tree's
  sign; ``visibility_dipole``: those votes as the start of ``dipole``; ``global``: the same with
  corrkit's own hidden point removal (:func:`corrkit.orientation.orient_globally`, no Open3D).

    python benchmarks/point_cloud_winding_orientation.py --shapes 0,1,7,14,17,57,66,67 \
        --out benchmarks/results/point_cloud_winding_orientation.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def point_areas(P: np.ndarray) -> np.ndarray:
    """Per-point areas: the package's point-cloud Laplacian's lumped mass (sign-free)."""
    from corrkit.pointcloud import point_cloud_laplacian

    return np.asarray(point_cloud_laplacian(P)[1].diagonal())


def winding_iterate(P: np.ndarray, N: np.ndarray, eps: float, iterations: int = 10) -> np.ndarray:
    """Flip normals whose outer offset is more inside than the inner one, by libigl's fast
    winding numbers of the current oriented cloud; repeated ``iterations`` times or until stable."""
    import igl

    from corrkit.pointcloud import mean_spacing

    P = np.ascontiguousarray(P, dtype=np.float64)
    A = point_areas(P)
    h = mean_spacing(P)
    N = N.copy()
    for _ in range(iterations):
        Q = np.concatenate([P + eps * h * N, P - eps * h * N])
        w = igl.fast_winding_number(P, np.ascontiguousarray(N), A, Q)
        flip = w[: len(P)] > w[len(P):]
        if not flip.any():
            break
        N[flip] *= -1.0
    return N


def winding_matrix(P: np.ndarray, N: np.ndarray, areas: np.ndarray, chunk: int = 1024) -> np.ndarray:
    """``K (n, n)`` float32 with ``K_ij = a_j (p_j - p_i) . n_j / (4 pi |p_j - p_i|^3)`` (``K_ii = 0``):
    the winding number at ``p_i`` of the other points is ``(K s)_i`` for signs ``s``."""
    P = np.asarray(P, dtype=np.float64)
    n = len(P)
    K = np.empty((n, n), dtype=np.float32)
    scale = np.asarray(areas, dtype=np.float64) / (4.0 * np.pi)
    proj = np.einsum("nd,nd->n", P, N)  # p_j . n_j
    for s0 in range(0, n, chunk):
        rows = slice(s0, min(n, s0 + chunk))
        D = P[None, :, :] - P[rows, None, :]
        r2 = np.einsum("ijd,ijd->ij", D, D)
        num = proj[None, :] - P[rows] @ N.T  # (p_j - p_i) . n_j
        with np.errstate(divide="ignore", invalid="ignore"):
            block = scale[None, :] * num / (r2 * np.sqrt(r2))
        block[~np.isfinite(block)] = 0.0  # the point itself (and duplicates)
        K[rows] = block
    return K


def winding_orient(P: np.ndarray, normals: np.ndarray, areas: np.ndarray | None = None,
                   max_sweeps: int = 200, k: int = 12) -> np.ndarray:
    """``normals`` with signs ``s`` that bring the winding number at every point (of all the other
    points) closest to 1/2, the value on a closed surface: ``min ||K s - 1/2||^2``
    (:func:`winding_matrix`; the idea of Xu et al., "Globally consistent normal orientation for
    point clouds by regularizing the winding-number field", 2023, on signs only). A flipped patch
    where two parts touch moves the winding number on the facing part by about 1, so it shows,
    where local propagation cannot see it. Descends from ``normals``' own signs, flipping at each
    sweep the points whose flip lowers the energy most among their ``k`` nearest."""
    from corrkit.pointcloud import knn, point_cloud_laplacian, unit_normals

    P = np.asarray(P, dtype=np.float64)
    N = unit_normals(normals)
    a = np.asarray(point_cloud_laplacian(P)[1].diagonal()) if areas is None else np.asarray(areas, dtype=np.float64)
    K = winding_matrix(P, N, a)
    s = np.ones(len(P), dtype=np.float32)
    r = K @ s - np.float32(0.5)
    c = np.einsum("ij,ij->j", K, K)
    idx = knn(P, k)[1]
    for _ in range(max_sweeps):
        gain = 4.0 * s * (r @ K) - 4.0 * c  # energy drop of flipping each point alone
        gain = np.where(gain > 0, gain, 0.0)
        flip = (gain > 0) & (gain >= gain[idx].max(axis=1))
        if not flip.any():
            break
        sel = np.flatnonzero(flip)
        r -= 2.0 * (K[:, sel] @ s[sel])
        s[sel] *= -1.0
    return N * s[:, None].astype(np.float64)


def visibility_votes(P: np.ndarray, N: np.ndarray, views: int = 64) -> np.ndarray:
    """Per point, the summed sign of ``n . (camera - p)`` over the views that see it (Open3D's
    hidden point removal, Katz et al. 2007), cameras on a sphere of 1.5x the bounding radius."""
    import open3d as o3d

    centre = P.mean(axis=0)
    radius = float(np.linalg.norm(P - centre, axis=1).max())
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    golden = np.pi * (3.0 - np.sqrt(5.0))
    vote = np.zeros(len(P))
    for v in range(views):  # a Fibonacci sphere of directions
        z = 1.0 - 2.0 * (v + 0.5) / views
        rho = np.sqrt(1.0 - z * z)
        d = np.array([rho * np.cos(golden * v), rho * np.sin(golden * v), z])
        cam = centre + 1.5 * radius * d
        _, seen = cloud.hidden_point_removal(cam, 100.0 * radius)
        seen = np.asarray(seen, dtype=np.int64)
        vote[seen] += np.sign(np.einsum("nd,nd->n", N[seen], cam - P[seen]))
    return vote


def dipole_orient_spectral(P: np.ndarray, N0: np.ndarray) -> np.ndarray:
    """The dipole descent (:func:`corrkit.orientation.dipole_orient`) started from the signs of the
    coupling's lowest eigenvector (a relaxation of the sign problem) instead of ``N0``'s own signs."""
    import scipy.sparse.linalg as sla

    from corrkit import orientation
    from corrkit.pointcloud import unit_normals

    N = unit_normals(N0)
    a = orientation.point_areas(P)
    M = orientation.dipole_coupling(P, N, orientation.DIPOLE_NEIGHBOURS, a)
    s = orientation.descend_signs(M, np.sign(sla.eigsh(M, 1, which="SA")[1][:, 0]))
    return orientation.outward_pieces(P, N * s[:, None], M, a)


def orient(method: str, P: np.ndarray, N0: np.ndarray) -> np.ndarray:
    """The normals of ``method`` for the cloud ``P`` (``N0``: :func:`estimate_normals`)."""
    from corrkit import orientation

    if method == "current":
        return N0
    if method == "wnreg":
        return winding_orient(P, N0)
    if method.startswith("wn"):
        return winding_iterate(P, N0, float(method[2:]))
    if method == "dipole_spectral":
        return dipole_orient_spectral(P, N0)
    if method.startswith("dipole"):
        k = int(method[6:]) if len(method) > 6 else orientation.DIPOLE_NEIGHBOURS
        return orientation.dipole_orient(P, N0, k=k)
    if method == "global":
        return orientation.orient_globally(P, N0)
    if method.startswith("global"):  # with another number of dipole neighbours: "global<k>"
        vote = orientation.visibility_votes(P, N0)
        return orientation.dipole_orient(P, N0 * np.where(vote < 0, -1.0, 1.0)[:, None], k=int(method[6:]))
    if method.startswith("visibility"):
        vote = visibility_votes(P, N0)
        N = N0 * np.where(vote < 0, -1.0, 1.0)[:, None]
        if method == "visibility_dipole":
            N = orientation.dipole_orient(P, N)
        return N
    raise ValueError(method)


def contact_points(mesh, P: np.ndarray, k: int = 30) -> np.ndarray:
    """Points with a shortcut neighbour (mesh geodesic over 3x the distance) among their ``k`` nearest."""
    from corrkit.geodesics import all_pairs_geodesics
    from corrkit.pointcloud import knn

    D = all_pairs_geodesics(mesh)
    dist, idx = knn(P, k)
    return (D[np.arange(len(P))[:, None], idx] > 3.0 * dist).any(axis=1)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,1,7,14,17,57,66,67")
    ap.add_argument("--methods", default="current,wn0.5,wn1,dipole,dipole_spectral,visibility,visibility_dipole")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from corrkit.derive import vertex_cloud
    from corrkit.geometry import vertex_normals
    from corrkit.pointcloud import estimate_normals

    for s in map(int, args.shapes.split(",")):
        if s >= 80:
            raise SystemExit("training shapes only (0-79)")
        mesh = ic.load_shape(s)
        P = vertex_cloud(mesh.vertices)
        Nm = vertex_normals(mesh.vertices, mesh.faces)
        contact = contact_points(mesh, P)
        from corrkit import pointcloud

        before, pointcloud.NORMAL_ORIENTATION = pointcloud.NORMAL_ORIENTATION, "outside"
        try:
            N0 = estimate_normals(P)  # the signs before (tree, outside vote)
        finally:
            pointcloud.NORMAL_ORIENTATION = before
        for m in args.methods.split(","):
            t = time.perf_counter()
            N = orient(m, P, N0)
            sec = time.perf_counter() - t
            wrong = np.einsum("nd,nd->n", N, Nm) < 0
            ic.emit_record({"shape": s, "method": m, "flipped": float(wrong.mean()),
                            "flipped_contact": float(wrong[contact].mean()), "contact_points": int(contact.sum()),
                            "seconds": sec}, args.out)


if __name__ == "__main__":
    main()
