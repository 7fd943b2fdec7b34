"""The noise gate of corrkit.orientation.estimate_normals (k None): PCA of 6 on clean clouds, 12 on noisy ones.

Truths independent of the code: a sphere's and a plane's exact normals, and the noise added by the
test itself (the gate must separate clouds by it, whatever their scale)."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import fibonacci_sphere

from corrkit import orientation as ori
from corrkit import pointcloud as pc


def random_sphere(n: int, noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` uniform random points on the unit sphere with Gaussian noise ``noise x sqrt(area)``,
    and the exact normals at the noise-free points."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    S = X / np.linalg.norm(X, axis=1, keepdims=True)
    return S + rng.normal(scale=noise * np.sqrt(4.0 * np.pi), size=S.shape), S


def random_plane(n: int, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """``n`` uniform random points on the unit square (z = 0), heights with noise ``noise`` (area 1)."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(size=(n, 2)), rng.normal(scale=noise, size=n) if noise else np.zeros(n)]


def median_angle(N: np.ndarray, truth: np.ndarray) -> float:
    """Median unsigned angle, in degrees."""
    return float(np.degrees(np.median(np.arccos(np.clip(np.abs(np.einsum("nd,nd->n", N, truth)), 0.0, 1.0)))))


@pytest.mark.parametrize("scale", [1.0, 1000.0])
def test_the_gate_tells_clean_from_noisy_spheres_and_planes_at_any_scale(scale):
    clean_sphere, _ = random_sphere(5000)
    noisy_sphere, _ = random_sphere(5000, noise=0.005)  # benchmarks/point_clouds.py's resampled noise
    assert ori.local_fit_noise(scale * clean_sphere) < 0.5 * ori.NOISE_GATE  # curvature alone: about 0.015
    assert ori.local_fit_noise(scale * noisy_sphere) > 1.2 * ori.NOISE_GATE
    assert ori.local_fit_noise(scale * random_plane(3000)) == pytest.approx(0.0, abs=1e-9)
    assert ori.local_fit_noise(scale * random_plane(3000, noise=0.01)) > 1.2 * ori.NOISE_GATE


def test_the_gate_gives_the_pca_of_6_on_a_clean_cloud_and_of_12_on_a_noisy_one():
    clean, _ = random_sphere(2000)
    noisy, _ = random_sphere(2000, noise=0.01)
    assert np.array_equal(ori.estimate_normals(clean, None), ori.estimate_normals(clean, ori.CLEAN_NEIGHBOURS))
    assert np.array_equal(ori.estimate_normals(noisy, None), ori.estimate_normals(noisy, ori.NOISY_NEIGHBOURS))


def test_on_a_noisy_sphere_the_gates_choice_is_the_closer_one():
    P, truth = random_sphere(5000, noise=0.005)
    gated = ori.estimate_normals(P, None)
    narrow = ori._pca(P, ori.CLEAN_NEIGHBOURS)[1]
    assert median_angle(gated, truth) < 0.6 * median_angle(narrow, truth)  # measured: 8 against 19 degrees


def test_two_clean_spheres_a_spacing_apart_get_exact_normals_at_the_contact():
    # Where two parts come within about a spacing (limbs that touch in a vertex cloud), the 12
    # nearest reach across the gap and the 6 nearest do not. (At 0.2-0.6 spacings both reach
    # across and the PCA of 6 is no better; on random samples of one sphere 12 is a little closer:
    # 0.9 against 1.2 degrees. The gate is for vertex-like clouds, where the 6 nearest are the ring.)
    A = fibonacci_sphere(3000)
    h = pc.mean_spacing(A)
    P = np.vstack([A, A + [2.0 + h, 0.0, 0.0]])
    truth = np.vstack([A, A])
    near = np.linalg.norm(P - [1.0 + 0.5 * h, 0.0, 0.0], axis=1) < 3.0 * h
    assert near.sum() > 40
    assert ori.local_fit_noise(P) < ori.NOISE_GATE
    gated = ori.estimate_normals(P, None)
    wide = ori._pca(P, ori.NOISY_NEIGHBOURS)[1]
    assert median_angle(gated[near], truth[near]) < 1.0  # measured: 0.01 degrees
    assert median_angle(wide[near], truth[near]) > 10.0  # measured: 28 degrees
    assert np.mean(np.einsum("nd,nd->n", gated, truth) > 0) > 0.99  # and outward


def test_the_default_stays_the_pca_of_12():
    clean, _ = random_sphere(2000)
    assert np.array_equal(ori.estimate_normals(clean), ori.estimate_normals(clean, 12))
