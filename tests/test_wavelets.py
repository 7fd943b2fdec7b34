"""Meyer tight frame and the Eq. (13) filter, against closed-form facts and an exact isometry."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit.wavelets import (
    filter_fmap,
    filter_mask,
    frame_energy,
    meyer_frame,
    meyer_scales,
    meyer_scaling_kernel,
    meyer_wavelet_kernel,
    pair_mask,
)


@pytest.mark.parametrize("n_scales", [2, 3, 4, 7, 10])
@pytest.mark.parametrize("lmax", [1e-3, 1.0, 42.0, 3.7e4])
def test_frame_is_tight_on_zero_to_lmax(n_scales, lmax):
    lam = np.concatenate([np.linspace(0.0, lmax, 50_001), [lmax]])
    G = frame_energy(meyer_frame(lam, n_scales, lmax))
    assert np.abs(G - 1.0).max() < 1e-14


def apply_filters(C: np.ndarray, frame_N: np.ndarray, frame_M: np.ndarray) -> np.ndarray:
    """``sum_l diag(g_N,l) C diag(g_M,l)`` computed literally (the reference for ``filter_mask``).

    ``C`` is ``(k_N, k_M)`` = target x source, as everywhere in corrkit.
    """
    out = np.zeros_like(np.asarray(C, dtype=np.float64))
    for gN, gM in zip(frame_N, frame_M, strict=True):
        out += gN[:, None] * C * gM[None, :]
    return out


def test_frame_decays_beyond_lmax_and_kernels_are_in_unit_interval():
    lam = np.linspace(0.0, 3.0, 3001)
    frame = meyer_frame(lam, 7, 1.0)
    assert (frame >= 0).all() and (frame <= 1 + 1e-15).all()
    G = frame_energy(frame)
    assert np.all(np.diff(G[lam >= 1.0]) <= 1e-15)  # monotone decay past lmax
    assert G[lam >= 2.0].max() == 0.0  # support of the finest wavelet ends at 2 lmax


def test_kernel_closed_form_values():
    # Band edges 2/3, 4/3, 8/3: h = 1 below 2/3 and 0 above 4/3; psi peaks (=1) at 4/3.
    assert meyer_scaling_kernel(np.array([0.0, 0.5, 2 / 3]))[:].tolist() == [1.0, 1.0, 1.0]
    assert meyer_scaling_kernel(np.array([4 / 3, 2.0])).tolist() == [0.0, 0.0]
    assert meyer_wavelet_kernel(np.array([4 / 3]))[0] == pytest.approx(1.0, abs=1e-15)
    assert meyer_wavelet_kernel(np.array([0.5, 2 / 3, 8 / 3, 3.0])).tolist() == [0.0, 0.0, 0.0, 0.0]
    # nu(1/2) = 1/2 by the symmetry nu(x) + nu(1-x) = 1, so h = psi = cos(pi/4) at x = 1.
    assert meyer_scaling_kernel(np.array([1.0]))[0] == pytest.approx(np.sqrt(0.5), abs=1e-15)
    assert meyer_wavelet_kernel(np.array([1.0]))[0] == pytest.approx(np.sqrt(0.5), abs=1e-15)


def test_scales_follow_pygsp_numbers():
    # PyGSP's Meyer scales: 4/(3 lmax) 2^j, j = Nf-2 .. 0 (the scaling kernel shares the coarsest).
    s = meyer_scales(12.0, 7)
    expected = 4.0 / (3.0 * 12.0) * 2.0 ** np.arange(5, -1, -1)
    assert np.allclose(s[1:], expected) and s[0] == s[1]
    # The finest wavelet peaks at lmax.
    assert meyer_wavelet_kernel(np.array([s[-1] * 12.0]))[0] == pytest.approx(1.0)


def test_default_lmax_is_largest_eigenvalue_and_zero_spectrum():
    ev = np.array([0.0, 0.3, 1.1, 2.5])
    assert np.array_equal(meyer_frame(ev, 5), meyer_frame(ev, 5, 2.5))
    f0 = meyer_frame(np.array([0.0]), 7)
    assert f0[:, 0].tolist() == [1.0] + [0.0] * 6
    with pytest.raises(ValueError):
        meyer_frame(ev, 1)


def test_mask_equals_literal_filter_sum_and_has_unit_diagonal():
    rng = np.random.default_rng(3)
    ev_M = np.sort(rng.uniform(0, 50, 23))
    ev_N = np.sort(rng.uniform(0, 60, 17))
    fM, fN = meyer_frame(ev_M, 7), meyer_frame(ev_N, 7)
    C = rng.normal(size=(17, 23))
    assert np.allclose(filter_mask(fN, fM) * C, apply_filters(C, fN, fM), atol=1e-14)
    assert np.allclose(filter_fmap(C, ev_M, ev_N, 7), apply_filters(C, fN, fM), atol=1e-14)
    same = pair_mask(ev_M, ev_M, 7)
    assert np.allclose(np.diag(same), 1.0, atol=1e-14)  # Cauchy-Schwarz equality: unit columns
    assert (same <= 1 + 1e-14).all()
    # Close eigenvalue ratios pass (near 1), distant ones are cut (ratio >= 4 shares no band).
    lam = np.array([1.0, 1.1, 8.0])
    m = pair_mask(lam, lam, 7, 8.0, 8.0)
    assert m[0, 1] > 0.99 and m[0, 2] == 0.0


def _bumpy_ellipsoid():
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=3)
    V = ms.current_mesh().vertex_matrix() * np.array([1.0, 1.3, 1.7])
    V = V + 0.05 * np.sin(3 * V[:, [1, 2, 0]])
    return V, ms.current_mesh().face_matrix()


def test_appendix_c_filtered_map_of_exact_isometry_is_the_coarse_map(monkeypatch):
    monkeypatch.setenv("CORRKIT_NO_CACHE", "1")
    from corrkit.maps import p2p_to_fmap
    from corrkit.shape import Shape

    V, F = _bumpy_ellipsoid()
    perm = np.random.default_rng(0).permutation(len(V))
    M = Shape(V, F)
    N = Shape(V[perm], np.argsort(perm)[F])
    ev_M, phi_M = M.eigenbasis(30)
    ev_N, phi_N = N.eigenbasis(30)
    assert np.diff(ev_M).min() > 1e-3  # non-repeated spectrum
    C = p2p_to_fmap(perm, phi_M, phi_N, N.mass)  # target vertex j is source vertex perm[j]
    assert np.allclose(np.abs(np.diag(C)), 1.0, atol=1e-8)
    filtered = filter_fmap(C, ev_M, ev_N, 7)
    assert np.allclose(filtered, C, atol=1e-8)
    # A non-isometric (random) map is changed by the filter.
    R = p2p_to_fmap(np.random.default_rng(1).integers(0, len(V), len(V)), phi_M, phi_N, N.mass)
    assert np.abs(filter_fmap(R, ev_M, ev_N, 7) - R).max() > 1e-2

