"""Noisy clouds' tangent planes and neighbourhoods: Laplacian variants on FAUST_r training shapes.

Does the resampled clouds' error (5000 random surface points, noise 0.5 % of sqrt(area)) come
from the tangent planes of noisy PCA normals or from the 45-degree tilt filter? Variants, each
applied only to clouds whose noise ratio
(:func:`point_cloud_noise_robust_orientation.noise_ratio`, 6 neighbours) exceeds 0.15, so that
vertex clouds (at most 0.109) are untouched:

- ``default``: the product;
- ``pcaK``: normals (tangent planes, tilt filter and orientation) from PCA over K neighbours
  instead of 12;
- ``tiltT``: the Laplacian's tilt filter at T degrees instead of 45 (90: no filter; the
  orientation's surface neighbours keep 45);
- ``pcaK_tiltT``: both;
- ``package``: ``robust_laplacian.point_cloud_laplacian`` (all 30 nearest, its own PCA planes);
- ``projectK``: the Laplacian (the default construction) built on the points projected onto their
  local PCA planes over K neighbours (denoised positions; the shape keeps its points).

The spectrum check: the first ten non-zero eigenvalues of the cloud (unit area) over the mesh's
(cotan), their mean; and the mean unsigned angle between the estimated normals and the mesh's
vertex normals at the nearest original vertex.

    python benchmarks/point_cloud_noisy_tangent_planes.py --shapes 0,7,23,57 \
        --out benchmarks/results/point_cloud_noisy_tangent_planes.jsonl
    python benchmarks/point_clouds.py --pairs train:12 --variants resampled --tangent-variant pca24 \
        --out benchmarks/results/point_clouds_train12_resampled_pca24.jsonl
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_cloud_noise_robust_orientation as noisy  # noqa: E402

#: Noise ratio (6 neighbours) over which a cloud counts as noisy; the vertex clouds reach 0.109.
NOISY = 0.15
_ORIGINAL: dict = {}


def is_noisy(P: np.ndarray) -> bool:
    """Whether the cloud's noise ratio exceeds :data:`NOISY`."""
    return noisy.noise_ratio(np.asarray(P, dtype=np.float64), noisy.NOISE_NEIGHBOURS) > NOISY


def use_variant(name: str) -> None:
    """Patch corrkit in this process so that point-cloud shapes use variant ``name`` (in-memory
    runs only: the cache keys do not name it)."""
    from corrkit import orientation, pointcloud

    _ORIGINAL.setdefault("normals", orientation.estimate_normals)
    _ORIGINAL.setdefault("laplacian", pointcloud.shape_point_cloud_laplacian)
    orientation.estimate_normals = _ORIGINAL["normals"]
    pointcloud.shape_point_cloud_laplacian = _ORIGINAL["laplacian"]
    pointcloud.POINT_CLOUD_CONSTRUCTION = "surface"
    if name == "default":
        return
    if name == "package":
        def package_if_noisy(P, normals, given_normals=False):
            if not given_normals and is_noisy(P):
                return pointcloud.point_cloud_laplacian(P)
            return _ORIGINAL["laplacian"](P, normals, given_normals)

        pointcloud.shape_point_cloud_laplacian = package_if_noisy
        return
    if name.startswith("project"):
        k_plane = int(name[len("project"):])

        def projected(P, normals, given_normals=False):
            if given_normals or not is_noisy(P):
                return _ORIGINAL["laplacian"](P, normals, given_normals)
            c, n, _ = noisy.local_planes(np.asarray(P, dtype=np.float64), k_plane)
            Q = P - np.einsum("nd,nd->n", P - c, n)[:, None] * n
            return _ORIGINAL["laplacian"](Q, normals, given_normals)

        pointcloud.shape_point_cloud_laplacian = projected
        return
    m = re.fullmatch(r"(?:pca(\d+))?_?(?:tilt(\d+))?", name)
    if not m or not (m.group(1) or m.group(2)):
        raise ValueError(name)
    if m.group(1):
        k = int(m.group(1))

        def wide_normals(P, k_default=12):
            return _ORIGINAL["normals"](P, k if is_noisy(P) else k_default)

        orientation.estimate_normals = wide_normals
    if m.group(2):
        tilt = float(m.group(2))

        def tilted(P, normals, given_normals=False):
            if given_normals or not is_noisy(P):
                return _ORIGINAL["laplacian"](P, normals, given_normals)
            return pointcloud.surface_point_cloud_laplacian(
                P, normals, max_tilt=tilt, min_dot=pointcloud.ESTIMATED_NORMAL_AGREEMENT,
                max_cut=pointcloud.MAX_AGREEMENT_CUT)

        pointcloud.shape_point_cloud_laplacian = tilted


def measure(i: int, variant: str, kind: str) -> dict:
    """Spectrum ratio and normal angle of shape ``i``'s cloud under ``variant``."""
    from corrkit.derive import resample_surface, vertex_cloud
    from corrkit.geometry import vertex_normals
    from corrkit.shape import Shape

    mesh = ic.load_shape(i)
    if kind == "resampled":
        P, nearest = resample_surface(mesh.vertices, mesh.faces, 5000, 0.005, seed=1000 + i)
    else:
        P, nearest = vertex_cloud(mesh.vertices), np.arange(mesh.n_vertices)
    use_variant(variant)
    S = Shape(P, None, f"{kind}_{i:03d}")
    ev = S.eigenbasis(11, use_cache=False)[0][1:]
    em = Shape(mesh.vertices, mesh.faces, f"mesh_{i:03d}").eigenbasis(11, use_cache=False)[0][1:]
    truth = vertex_normals(mesh.vertices, mesh.faces)[nearest]
    angle = np.degrees(np.arccos(np.clip(np.abs(np.einsum("nd,nd->n", S.normals, truth)), 0, 1)))
    W = S.laplacian[0]
    use_variant("default")
    return {"shape": i, "kind": kind, "variant": variant, "noise_ratio6": noisy.noise_ratio(P, 6),
            "spectrum_ratio": float(np.mean(ev / em)), "normal_angle_mean": float(angle.mean()),
            "normal_angle_median": float(np.median(angle)), "stiffness_nnz": int(W.nnz),
            "W_sum": float(abs(W).sum())}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default="0,7,23,57")
    ap.add_argument("--kinds", default="resampled")
    ap.add_argument("--variants", default="default,pca24,pca40,tilt60,tilt90,pca24_tilt60,package")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    for kind in args.kinds.split(","):
        for i in map(int, args.shapes.split(",")):
            for v in args.variants.split(","):
                rec = measure(i, v, kind)
                with Path(args.out).open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                print(f"{kind} {i:03d} {v:14s} noise {rec['noise_ratio6']:.3f} spectrum {rec['spectrum_ratio']:.3f} "
                      f"angle {rec['normal_angle_mean']:.1f} / {rec['normal_angle_median']:.1f}", flush=True)


if __name__ == "__main__":
    main()
