"""The experimental fully spectral partial matching (:mod:`corrkit.experimental.fspm`) on a plane cut.

The bumpy torus of ``tests/meshes.py`` cut by a plane to 70 % of its area (``cut_pair``,
``tests/partial_fixtures.py``; the cut keeps the index map to the full shape, the ground truth).
Mean edge length: about 0.041 sqrt(area). Errors are mean geodesic errors on the full shape over the kept
part, in units of sqrt(area).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from corrkit.experimental.fspm import fspm_fit, fspm_map, fspm_part_to_full, latent_basis
from corrkit.partial import CommonScale, Partiality


@pytest.fixture(scope="module")
def spectra(cut_pair):
    """``(full, part, kept, D, ratio, phi_F, ev_F, phi_P, ev_P, mass_F)`` in the common scale, 20 part functions."""
    full, part, kept, D, _ = cut_pair
    ratio = part.area / full.area
    part_c, full_c = CommonScale(part, part.area / ratio), CommonScale(full, full.area)
    k = 20
    k_F = Partiality("target", ratio).full_size(k)
    ev_P, phi_P = part_c.eigenbasis(k)
    ev_F, phi_F = full_c.eigenbasis(k_F)
    return full, part, kept, D, ratio, phi_F, ev_F, phi_P, ev_P, full_c.mass


def test_the_ground_truth_latent_basis_reads_back_the_identity(spectra):
    """The part's eigenfunctions extended by zero, projected on the full shape's basis (Q of the true map):
    the pointwise read-out of :func:`fspm_map` is the identity within a fifth of an edge on average, and
    exact on over 60 % of the vertices."""
    full, part, kept, D, _, phi_F, _, phi_P, _, mass_F = spectra
    ext = np.zeros((full.n_vertices, phi_P.shape[1]))
    ext[kept] = phi_P
    Q = phi_F.T @ (mass_F[:, None] * ext)
    edge = full.mean_edge_length / np.sqrt(full.area)
    land = fspm_map(phi_F, phi_P, Q)
    assert D[kept, land].mean() < 0.2 * edge, (D[kept, land].mean(), edge)
    assert (land == kept).mean() > 0.6


def test_the_latent_basis_is_orthonormal_for_the_full_shapes_mass(spectra):
    """``(Phi_F Q)^T A_F (Phi_F Q) = I`` (the common scale: ``A_F`` sums to 1), and ``Q`` has the slanted
    size ``(ceil(k / r), k)``; the descent lowers the energy from its start."""
    _, _, _, _, ratio, phi_F, ev_F, phi_P, ev_P, mass_F = spectra
    rng = np.random.default_rng(0)
    f = rng.random((len(mass_F), 12))
    a = phi_F.T @ (mass_F[:, None] * f)
    b = rng.standard_normal((phi_P.shape[1], 12))
    res = fspm_fit(ev_F, ev_P, a, b, ratio, irls=1)
    assert res.Q.shape == (int(np.ceil(20 / ratio - 1e-9)), 20)
    B = latent_basis(phi_F, res.Q)
    np.testing.assert_allclose(B.T @ (mass_F[:, None] * B), np.eye(20), atol=1e-8)
    assert res.energies[-1] < res.energies[0]


def test_a_partial_cut_against_its_full_shape_recovers_the_identity_on_the_kept_part(cut_pair):
    """8 landmarks on the kept part: the fit alone within 2.5 edge lengths on average (a coarse start, far
    from the ground-truth Q's read-out), and the product's partial IFM from it within one edge length."""
    from corrkit.partial import map_area_ratio
    from corrkit.partial_refine import init_from_map
    from corrkit.pipeline import refine

    full, part, kept, D, _ = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    on = np.random.default_rng(0).choice(part.n_vertices, 8, replace=False)
    ratio = part.area / full.area
    land, res = fspm_part_to_full(part, full, ratio, k=20, lm_part=on, lm_full=kept[on])
    assert land.shape == (part.n_vertices,)
    assert D[kept, land].mean() < 2.5 * edge, (D[kept, land].mean(), edge)
    lm = np.stack([kept[on], on], axis=1)
    r = min(map_area_ratio(part, full, np.arange(part.n_vertices), land), 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        init = init_from_map(full, part, land, Partiality("target", r), 20, lm)
        *_, last = refine(full, part, init, "ifm", {"partial": "target", "partial_ratio": r})
    assert D[kept, last.p2p].mean() < edge, (D[kept, last.p2p].mean(), edge)
