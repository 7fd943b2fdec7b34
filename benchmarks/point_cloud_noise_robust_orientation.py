"""Noise-robust global orientation: flipped-sign rates of orientation variants on training clouds.

For each FAUST_r training shape, as a noisy resampled cloud (5000 random surface points, seed
1000 + shape, Gaussian noise 0.5 % of sqrt(area)) and as a vertex cloud, the PCA normals are
signed by the outside vote, then by the visibility votes, then by one of these global steps:

- ``dipole``: :func:`corrkit.orientation.dipole_orient` as in the default;
- ``keep_votes``: the dipole result, but points whose visibility vote is confident
  (``|vote| >= c``) keep the vote's sign;
- ``skip_if_noisy``: no dipole step when the cloud's noise ratio (:func:`noise_ratio`) is over a
  threshold (reported as the ratio itself; the flipped rate is then ``visibility``'s). The variant
  itself is :func:`orient_globally_skip_noisy`; ``benchmarks/point_clouds.py --noise-limit 0.15``
  matches with it (:func:`use_skip_noisy`);
- ``projected``: the dipole coupling computed on the points projected onto their local PCA planes
  (denoised positions), the normals unchanged;
- ``wide``: the dipole coupling over 60 neighbours instead of 30.

Flipped: the percentage of points whose normal has a negative dot product with the mesh's vertex
normal at the nearest original vertex (vertex clouds: the vertex itself).

    python benchmarks/point_cloud_noise_robust_orientation.py --shapes 0,1,7,57 \
        --out benchmarks/results/point_cloud_noise_robust_orientation.jsonl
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


def local_planes(P: np.ndarray, k: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point: the neighbourhood centroid, the PCA normal and the rms distance to the PCA plane."""
    from corrkit.pointcloud import knn

    _, idx = knn(P, k)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1)
    c = nb.mean(axis=1)
    X = nb - c[:, None, :]
    w, v = np.linalg.eigh(np.einsum("nki,nkj->nij", X, X))
    return c, v[:, :, 0], np.sqrt(np.maximum(w[:, 0], 0.0) / nb.shape[1])


def noise_ratio(P: np.ndarray, k: int = 12) -> float:
    """Median rms residual of the local PCA plane fits (a point and its ``k`` nearest) over the mean
    point spacing. With ``k = 6`` (:data:`NOISE_NEIGHBOURS`): 0.091-0.109 on the 80 training vertex
    clouds, 0.05 on noise-free random samples, 0.13 / 0.17 / 0.20 at noise 0.25 / 0.375 / 0.5 %."""
    from corrkit.pointcloud import mean_spacing

    return float(np.median(local_planes(P, k)[2]) / mean_spacing(P))


#: The variant "skip the dipole step on noisy clouds": its limit on :func:`noise_ratio` at
#: :data:`NOISE_NEIGHBOURS`, between the vertex clouds (at most 0.109) and 0.5 % noise (0.20).
NOISE_RATIO_LIMIT = 0.15
NOISE_NEIGHBOURS = 6


def orient_globally_skip_noisy(P: np.ndarray, normals: np.ndarray, limit: float = NOISE_RATIO_LIMIT) -> np.ndarray:
    """:func:`corrkit.orientation.orient_globally`, but on a cloud whose :func:`noise_ratio` (6
    neighbours) exceeds ``limit`` only the visibility votes sign the normals (no dipole step)."""
    from corrkit import orientation as o

    N = np.asarray(normals, dtype=np.float64)
    vote = o.visibility_votes(P, N)
    N = N * np.where(vote < 0, -1.0, 1.0)[:, None]
    return N if noise_ratio(P, NOISE_NEIGHBOURS) > limit else o.dipole_orient(P, N)


def use_skip_noisy(limit: float) -> None:
    """Make :func:`corrkit.pointcloud.estimate_normals` use :func:`orient_globally_skip_noisy` in
    this process (the variant; point clouds' cache keys do not name it, so only for in-memory runs)."""
    from corrkit import orientation as o

    o.orient_globally = lambda P, normals: orient_globally_skip_noisy(P, normals, limit)


def quadric_noise_ratio(P: np.ndarray, N: np.ndarray, k: int = 20) -> float:
    """Median rms residual of local quadric fits (height over the PCA plane, curvature removed) over
    the mean point spacing: about ``sigma / h`` for Gaussian noise ``sigma``, near 0 without noise."""
    from corrkit.pointcloud import knn, mean_spacing

    _, idx = knn(P, k)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1) - P[:, None, :]
    n = N / np.linalg.norm(N, axis=1, keepdims=True)
    a = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(n, a)
    x, y, z = (np.einsum("nkd,nd->nk", nb, e) for e in (a, b, n))
    A = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=2)
    rhs = np.einsum("nki,nk->ni", A, z)[:, :, None]
    coef = np.linalg.solve(np.einsum("nki,nkj->nij", A, A) + 1e-12 * np.eye(6), rhs)[:, :, 0]
    res = np.sqrt(np.mean((np.einsum("nki,ni->nk", A, coef) - z) ** 2, axis=1) * (k + 1) / (k + 1 - 6))
    return float(np.median(res) / mean_spacing(P))


def dipole_on(Pc: np.ndarray, P: np.ndarray, N: np.ndarray, k: int) -> np.ndarray:
    """The dipole step with the coupling computed on positions ``Pc``, areas from ``P``."""
    from corrkit import orientation as o

    a = o.point_areas(P)
    M = o.dipole_coupling(Pc, N, k, a)
    s = o.descend_signs(M, np.ones(len(P)))
    return o.outward_pieces(P, N * s[:, None], M, a)


def measure(i: int, kind: str, noise: float) -> dict:
    """The record of training shape ``i`` as a ``kind`` (resampled/vertices) cloud."""
    from corrkit import orientation as o
    from corrkit import pointcloud as pc
    from corrkit.derive import resample_surface
    from corrkit.geometry import vertex_normals

    mesh = ic.load_shape(i)
    truth = vertex_normals(mesh.vertices, mesh.faces)
    if kind == "resampled":
        P, near = resample_surface(mesh.vertices, mesh.faces, 5000, noise, seed=1000 + i)
    else:
        P, near = np.array(mesh.vertices, dtype=np.float64), np.arange(mesh.n_vertices)
    T = truth[near]
    saved = pc.NORMAL_ORIENTATION
    try:
        pc.NORMAL_ORIENTATION = "outside"
        N0 = pc.estimate_normals(P)
    finally:
        pc.NORMAL_ORIENTATION = saved
    vote = o.visibility_votes(P, N0)
    Nv = N0 * np.where(vote < 0, -1.0, 1.0)[:, None]
    Ng = o.dipole_orient(P, Nv)
    rec = {"shape": i, "kind": kind, "noise": noise if kind == "resampled" else 0.0,
           "noise_ratio": noise_ratio(P), "noise_ratio6": noise_ratio(P, 6),
           "quadric_noise_ratio": quadric_noise_ratio(P, N0), "seen_fraction": float(np.mean(vote != 0)),
           "flipped_outside": flipped(N0, T), "flipped_visibility": flipped(Nv, T), "flipped_dipole": flipped(Ng, T)}
    for c in (1, 2, 3, 5):
        conf = np.abs(vote) >= c
        Nk = Ng.copy()
        bad = conf & (np.einsum("nd,nd->n", Nk, Nv) < 0)
        Nk[bad] *= -1.0
        rec[f"flipped_keep_votes{c}"] = flipped(Nk, T)
        rec[f"confident{c}"] = float(conf.mean())
    c, _, _ = local_planes(P)
    n_loc = pc.unit_normals(Nv)
    Pp = P - np.einsum("nd,nd->n", P - c, n_loc)[:, None] * n_loc
    rec["flipped_projected"] = flipped(dipole_on(Pp, P, Nv, o.DIPOLE_NEIGHBOURS), T)
    rec["flipped_wide60"] = flipped(dipole_on(P, P, Nv, 60), T)
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,1,7,57", help="training shapes (0-79)")
    ap.add_argument("--kinds", default="resampled,vertices")
    ap.add_argument("--noise", type=float, default=0.005, help="noise, a fraction of sqrt(area)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    shapes = [int(s) for s in args.shapes.split(",")]
    if any(s >= 80 for s in shapes):
        raise SystemExit("training shapes only (0-79)")
    for i in shapes:
        for kind in args.kinds.split(","):
            rec = measure(i, kind, args.noise)
            with Path(args.out).open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
