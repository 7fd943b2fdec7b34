"""Cotangent Laplacian and eigenbasis against analytic spectra and invariants."""

import numpy as np
import pytest
from meshes import grid, icosphere

from corrkit.geometry import cotan_laplacian, face_areas
from corrkit.shape import Shape
from corrkit.spectral import fix_signs, laplacian_eigenbasis


def test_stiffness_is_symmetric_with_zero_row_sums_and_mass_is_area():
    V, F = grid(12, 9, 2.0, 1.0, jitter=0.2)
    W, A = cotan_laplacian(V, F)
    assert abs(W - W.T).max() < 1e-12
    assert np.abs(np.asarray(W.sum(axis=1))).max() < 1e-10
    assert np.isclose(A.diagonal().sum(), face_areas(V, F).sum())
    # a linear function is harmonic in the interior of a flat mesh
    f = 0.3 * V[:, 0] - 0.7 * V[:, 1]
    interior = (V[:, 0] > 1e-9) & (V[:, 0] < 2 - 1e-9) & (V[:, 1] > 1e-9) & (V[:, 1] < 1 - 1e-9)
    assert np.abs((W @ f)[interior]).max() < 1e-10


def test_unit_sphere_spectrum_matches_l_times_l_plus_one():
    V, F = icosphere(5)
    evals, evecs = laplacian_eigenbasis(*cotan_laplacian(V, F), 36)
    expected = np.concatenate([[l * (l + 1)] * (2 * l + 1) for l in range(6)])  # 36 values
    assert evals[0] == 0.0
    np.testing.assert_allclose(evals, expected, rtol=5e-3, atol=1e-6)


def test_flat_rectangle_neumann_spectrum():
    a, b = 2.0, 1.0
    V, F = grid(81, 41, a, b)
    evals, _ = laplacian_eigenbasis(*cotan_laplacian(V, F), 12)
    exact = np.sort([np.pi**2 * (m**2 / a**2 + n**2 / b**2) for m in range(8) for n in range(8)])[:12]
    np.testing.assert_allclose(evals[1:], exact[1:], rtol=1e-2)


def test_eigenvectors_are_mass_orthonormal_with_deterministic_signs():
    V, F = icosphere(3)
    W, A = cotan_laplacian(V, F)
    evals, evecs = laplacian_eigenbasis(W, A, 20)
    gram = evecs.T @ (A.diagonal()[:, None] * evecs)
    np.testing.assert_allclose(gram, np.eye(20), atol=1e-10)
    again = laplacian_eigenbasis(W, A, 20)[1]
    np.testing.assert_array_equal(evecs, again)
    flipped = fix_signs(-evecs.copy(), A.diagonal())
    np.testing.assert_allclose(flipped, evecs)


def test_disk_cache_skips_the_solver_and_survives_corruption(tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    V, F = icosphere(3)
    first = Shape(V, F).eigenbasis(15)
    files = list((tmp_path / "eigen").glob("*.npz"))
    assert len(files) == 1

    import corrkit.spectral as spectral

    def boom(*a, **k):
        raise AssertionError("solver called although the cache holds the basis")

    monkeypatch.setattr(spectral, "laplacian_eigenbasis", boom)
    cached = Shape(V, F).eigenbasis(10)  # fewer pairs than stored: sliced from the cache
    np.testing.assert_array_equal(cached[1], first[1][:, :10])

    files[0].write_bytes(files[0].read_bytes()[:200])  # truncated file
    monkeypatch.undo()
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    again = Shape(V, F).eigenbasis(15)
    np.testing.assert_allclose(again[1], first[1])


def test_cache_key_depends_on_content():
    V, F = icosphere(2)
    V2 = V.copy()
    V2[0, 0] += 1e-9
    assert Shape(V, F).content_key != Shape(V2, F).content_key
    assert Shape(V, F).content_key == Shape(V.copy(), F.copy()).content_key


@pytest.mark.parametrize("k", [1, 5])
def test_small_k(k):
    V, F = icosphere(2)
    evals, evecs = Shape(V, F).eigenbasis(k, use_cache=False)
    assert evals.shape == (k,) and evecs.shape == (len(V), k)
