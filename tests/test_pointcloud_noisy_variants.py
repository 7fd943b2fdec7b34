"""benchmarks/point_cloud_noisy_tangent_planes.py: its variants change noisy clouds only."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import point_cloud_noisy_tangent_planes as tangent  # noqa: E402


def sphere(n: int, noise: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    return P + rng.normal(scale=noise * np.sqrt(4 * np.pi), size=P.shape)


def laplacian_sum(P: np.ndarray) -> float:
    from corrkit import orientation, pointcloud

    W, _ = pointcloud.shape_point_cloud_laplacian(P, orientation.estimate_normals(P))
    return float(abs(W).sum())


def test_the_variants_touch_noisy_clouds_only():
    clean, noisy = sphere(2000, 0.0), sphere(2000, 0.01)  # noise ratios 0.02 and 0.22
    assert not tangent.is_noisy(clean) and tangent.is_noisy(noisy)
    try:
        tangent.use_variant("default")
        before = laplacian_sum(clean), laplacian_sum(noisy)
        for variant in ("tilt90", "pca24", "package", "project12"):
            tangent.use_variant(variant)
            after = laplacian_sum(clean), laplacian_sum(noisy)
            assert after[0] == before[0], variant
            assert abs(after[1] - before[1]) > 1e-6 * before[1], variant
    finally:
        tangent.use_variant("default")
    assert laplacian_sum(noisy) == before[1]
