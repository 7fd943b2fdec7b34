"""Noisy clouds: the global orientation skips the dipole step (corrkit.orientation.noise_ratio)."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit import orientation as ori
from corrkit import pointcloud as pc


def noisy_torus(noise: float, n: int = 5000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A torus (R = 1, r = 0.5) sampled uniformly in area, with Gaussian noise of ``noise`` point
    spacings on every coordinate. Returns points and true outward normals."""
    rng = np.random.default_rng(seed)
    R, r = 1.0, 0.5
    u, v = rng.uniform(0, 2 * np.pi, (2, 4 * n))
    keep = rng.uniform(0, R + r, 4 * n) < R + r * np.cos(v)
    u, v = u[keep][:n], v[keep][:n]
    out = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], axis=1)
    P = np.stack([R * np.cos(u), R * np.sin(u), 0 * u], axis=1) + r * out
    return P + rng.normal(scale=noise * pc.mean_spacing(P), size=P.shape), out


def noisy_sphere(noise: float, n: int = 5000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random points on the unit sphere with Gaussian noise of ``noise`` point spacings."""
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(n, 3))
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    return S + rng.normal(scale=noise * pc.mean_spacing(S), size=S.shape), S


def inward(N: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(np.einsum("nd,nd->n", N, truth) < 0))


def test_noise_ratio_tells_a_noisy_cloud_from_a_clean_one():
    clean, _ = noisy_torus(0.0)
    noisy, _ = noisy_torus(0.35)
    assert ori.noise_ratio(clean) < 0.05 < ori.NOISE_RATIO_LIMIT < ori.noise_ratio(noisy)


@pytest.mark.parametrize("shape", [noisy_sphere, noisy_torus])
def test_noisy_clouds_get_outward_estimated_normals(shape, monkeypatch):
    """Noise of 0.35 spacings (about FAUST_r's resampled clouds): with the dipole step forced, 12-13 %
    of the normals end inward (measured); skipping it leaves 0.2 % or fewer."""
    P, truth = shape(0.35)
    assert inward(pc.estimate_normals(P), truth) <= 0.005
    monkeypatch.setattr(ori, "NOISE_RATIO_LIMIT", np.inf)
    assert inward(pc.estimate_normals(P), truth) > 0.05


def test_the_noise_limit_is_part_of_the_point_cloud_cache_key(monkeypatch):
    before = pc.point_cloud_laplacian_tag()
    monkeypatch.setattr(ori, "NOISE_RATIO_LIMIT", 0.3)
    assert pc.point_cloud_laplacian_tag() != before
