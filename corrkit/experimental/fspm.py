"""Fully spectral partial matching (after Litany, Rodolà, Bronstein & Bronstein, CGF 2017), experimental.

Clean-room implementation from the paper's idea, not on the product path (see docs/studies/fspm10.md).

A part ``P`` of a full shape ``F`` (area ratio ``r = area(P) / area(F)``). PFM (:mod:`corrkit.partial_init`)
fits a functional map and a pointwise part indicator on ``F`` by alternation. Here no indicator is
optimised: a *latent basis* ``Phi_F Q`` on the full shape is sought, with ``Q`` of shape ``(k_F, k_P)``
(``k_F = ceil(k_P / r)``, Weyl's law) and orthonormal columns, such that

- it is quasi-harmonic: ``Q^T Lambda_F Q`` is nearly diagonal (the joint-diagonalisation term, and the
  Laplacian commutativity ``Lambda_F Q ~ Q Lambda_P`` in the least-squares start);
- it is coupled to the part's eigenbasis by descriptors: ``<f_p, (Phi_F Q)_j>_F ~ <g_p, psi_j>_P``, i.e.
  ``Q^T a_p ~ b_p`` with ``a_p = Phi_F^T A_F f_p`` and ``b_p = Phi_P^T A_P g_p``. The full shape's
  descriptor ``f_p`` is integrated over all of ``F``, so the coupling can only hold when the latent
  functions vanish off the part: the basis *localises itself* on the latent corresponding part;
- ``Q`` keeps to a slanted diagonal of slope ``1 / r`` (a soft penalty, :func:`corrkit.partial.slanted_mask`).

``Q`` is then the functional map from the part to the full shape, and the pointwise map matches each
part vertex ``x`` to the full vertex ``y`` whose latent coordinates ``(Phi_F Q)[y]`` are nearest to
``Phi_P[x]``.

Conventions. All spectral data are in one scale, the full shape's unit area
(:class:`corrkit.partial.CommonScale`): ``Phi_F^T A_F Phi_F = I`` with ``sum(A_F) = 1`` and
``Phi_P^T A_P Phi_P = I`` with ``sum(A_P) = r``, so the latent basis is orthonormal for ``A_F``
exactly when ``Q^T Q = I`` (:func:`latent_basis`). The returned map is ``land[x]`` = full vertex of part
vertex ``x`` (part -> full); for corrkit's ``p2p`` (over the *target*), a partial target's ``p2p`` is
``land`` itself.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..partial import slanted_mask

#: Weights of the energy (data term normalised by its value at the start; see :func:`fspm_fit`).
W_OFF = 1.0
W_SLANT = 1.0
W_COMM = 1e-2
#: Widths of :func:`geodesic_descriptors`, in ``sqrt(area(full))``.
GEODESIC_WIDTHS = (0.1, 0.2, 0.4)


@dataclass
class FspmResult:
    """``Q (k_F, k_P)`` with orthonormal columns, the energies along the descent, and timings."""

    Q: np.ndarray
    energies: list[float] = field(default_factory=list)
    seconds: float = 0.0


def _polar(X: np.ndarray) -> np.ndarray:
    """The nearest matrix with orthonormal columns (polar factor, by SVD)."""
    U, _, Vt = np.linalg.svd(X, full_matrices=False)
    return U @ Vt


def _energy(Q, a, b, lam_F, S, w_off, w_slant):
    """``(energy, Euclidean gradient)`` of ``||Q^T a - b||^2 + w_off off(Q^T L Q) + w_slant ||S . Q||^2``."""
    R = Q.T @ a - b  # (k_P, p)
    LQ = lam_F[:, None] * Q
    M = Q.T @ LQ
    X = M - np.diag(np.diag(M))
    e = float((R**2).sum() + w_off * (X**2).sum() + w_slant * (S * Q**2).sum())
    g = 2.0 * a @ R.T + 4.0 * w_off * LQ @ X + 2.0 * w_slant * S * Q
    return e, g


def fspm_fit(ev_F: np.ndarray, ev_P: np.ndarray, a: np.ndarray, b: np.ndarray, ratio: float,
             w_off: float = W_OFF, w_slant: float = W_SLANT, w_comm: float = W_COMM,
             iterations: int = 300, irls: int = 3) -> FspmResult:
    """The latent basis coefficients ``Q (k_F, k_P)``, ``Q^T Q = I`` (see the module docstring).

    ``ev_F (k_F,)``/``ev_P (k_P,)``: eigenvalues in the common scale; ``a (k_F, p)``/``b (k_P, p)``: the
    descriptors' coefficients on the full shape's and the part's eigenbases (same columns). The eigenvalue
    terms are divided by ``ev_F[-1]^2`` and the data term by its value at the least-squares start, so the
    weights are scale free. Start: the least-squares ``Q`` of the data, commutativity (``w_comm``) and slant
    terms with no orthogonality (row-separable), projected onto orthonormal columns; then Riemannian
    gradient descent on the Stiefel manifold (polar retraction, backtracking line search). ``irls`` rounds
    reweight the descriptor columns by their residual (the robust l2,1 coupling of the paper).
    """
    t0 = time.perf_counter()
    k_F, k_P = len(ev_F), len(ev_P)
    scale = max(float(ev_F[-1]), 1e-12)
    lam_F = np.asarray(ev_F, dtype=np.float64) / scale
    lam_P = np.asarray(ev_P, dtype=np.float64) / scale
    S = slanted_mask(k_F, k_P, k_F / k_P) * max(k_F, k_P) ** 2 / k_F  # order-1 entries away from the line
    col_w = np.ones(a.shape[1])
    # least-squares start: rows of Q^T are independent given the penalties (one k_F x k_F solve per column)
    aw = a * col_w[None, :]
    gram = aw @ a.T
    rhs = aw @ b.T  # (k_F, k_P)
    Q = np.empty((k_F, k_P))
    ridge = 1e-8 * max(np.trace(gram) / k_F, 1e-12)
    norm0 = max(float((b**2).sum()), 1e-300)
    for j in range(k_P):
        pen = norm0 * (w_comm * (lam_F - lam_P[j]) ** 2 + w_slant * S[:, j]) + ridge
        Q[:, j] = np.linalg.solve(gram + np.diag(pen), rhs[:, j])
    Q = _polar(Q)
    energies: list[float] = []
    for _round in range(max(1, int(irls))):
        R = np.linalg.norm(Q.T @ a - b, axis=0)
        col_w = 1.0 / np.maximum(R, 1e-3 * max(float(R.mean()), 1e-300)) if _round else np.ones(a.shape[1])
        sw = np.sqrt(col_w)
        aw, bw = a * sw, b * sw
        unit = max(float(((Q.T @ aw - bw) ** 2).sum()), 1e-300)
        aw, bw = aw / math.sqrt(unit), bw / math.sqrt(unit)
        step = 1.0
        e, g = _energy(Q, aw, bw, lam_F, S, w_off, w_slant)
        for _ in range(int(iterations)):
            sym = Q.T @ g
            rg = g - Q @ (0.5 * (sym + sym.T))  # Riemannian gradient on the Stiefel manifold
            gn = float((rg**2).sum())
            if gn < 1e-14:
                break
            while step > 1e-10:
                Qn = _polar(Q - step * rg)
                en, gnew = _energy(Qn, aw, bw, lam_F, S, w_off, w_slant)
                if en <= e - 1e-4 * step * gn:
                    break
                step *= 0.5
            else:
                break
            if e - en < 1e-9 * max(e, 1e-300):
                Q, e, g = Qn, en, gnew
                break
            Q, e, g = Qn, en, gnew
            step *= 2.0
            energies.append(e)
    return FspmResult(Q=Q, energies=energies, seconds=time.perf_counter() - t0)


def latent_basis(phi_F: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The latent basis ``Phi_F Q (n_F, k_P)`` on the full shape: ``A_F``-orthonormal when ``Q^T Q = I``."""
    return phi_F @ Q


def fspm_map(phi_F: np.ndarray, phi_P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``land (n_P,)``: the full vertex of each part vertex, nearest in the latent coordinates."""
    from ..maps import nearest_neighbors

    return nearest_neighbors(phi_P, latent_basis(phi_F, Q))


def fspm_descriptors(ev_F, phi_F, ev_P, phi_P, mass_P, lm_F=None, lm_P=None, n_energies: int = 100,
                     subsample: int = 5, landmark_energies: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """``(f (n_F, d), g (n_P, d))``: WKS and landmark WKS of both shapes on one energy grid.

    Energies between the full shape's ``lambda_2`` and the part's ``lambda_k`` (common scale, as
    :func:`corrkit.partial_init.common_wks`). Unlike PFM's descriptors, a column is *not* normalised on
    each shape (the full shape's column is integrated over all of ``F`` by the coupling, and must equal
    the part's pointwise on the part): both shapes' columns are divided by the part's norm.
    """
    from ..descriptors import landmark_wks, wks

    bounds = (float(np.log(max(ev_F[1], 1e-300))), float(np.log(max(ev_P[-1], 1e-300))))
    f = [wks(ev_F, phi_F, n_energies, bounds=bounds)[:, ::subsample]]
    g = [wks(ev_P, phi_P, n_energies, bounds=bounds)[:, ::subsample]]
    if lm_F is not None and len(lm_F):
        f.append(landmark_wks(ev_F, phi_F, lm_F, landmark_energies, bounds=bounds))
        g.append(landmark_wks(ev_P, phi_P, lm_P, landmark_energies, bounds=bounds))
    f, g = np.hstack(f), np.hstack(g)
    norms = np.sqrt((mass_P[:, None] * g**2).sum(axis=0))
    norms = np.maximum(norms, 1e-12 * max(float(norms.max()), 1e-300))
    return f / norms, g / norms


def geodesic_descriptors(part, full, lm_part, lm_full, widths=GEODESIC_WIDTHS) -> tuple[np.ndarray, np.ndarray]:
    """``(f (n_F, l w), g (n_P, l w))``: Gaussians ``exp(-d^2 / 2 s^2)`` of the geodesic distance to each landmark.

    Heat-method geodesics (:mod:`corrkit.evaluation`), in units of ``sqrt(area(full))`` on both shapes (the
    common scale; the part is not rescaled), for each width ``s`` of ``widths`` (same unit). Distances
    from a landmark do not see a plane cut away from the geodesics, so these columns hold on the part.
    """
    from ..evaluation import geodesic_solver

    unit = 1.0 / math.sqrt(float(full.area))
    d_P = geodesic_solver(part, for_matching=True).distances(np.asarray(lm_part)).T * unit
    d_F = geodesic_solver(full, for_matching=True).distances(np.asarray(lm_full)).T * unit
    f = np.hstack([np.exp(-d_F**2 / (2 * s * s)) for s in widths])
    g = np.hstack([np.exp(-d_P**2 / (2 * s * s)) for s in widths])
    return f, g


def fspm_part_to_full(part, full, ratio: float, k: int = 30, lm_part=None, lm_full=None,
                      descriptor_k: int = 100, geodesic: float = 0.0, **fit) -> tuple[np.ndarray, FspmResult]:
    """``(land (n_P,) part vertex -> full vertex, FspmResult)`` for two :class:`~corrkit.shape.Shape`.

    ``ratio`` is the part's area fraction (it sets ``k_F`` and the common scale, the part scaled to
    area ``ratio``); ``k`` part functions; landmarks (indices on each shape, same order) add landmark
    WKS columns; ``geodesic > 0`` adds :func:`geodesic_descriptors` of the landmarks, the group weighted ``geodesic``
    times the spectral descriptors;
    ``fit`` goes to :func:`fspm_fit`.
    """
    from ..partial import CommonScale, Partiality

    part_c = CommonScale(part, float(part.area) / float(ratio))
    full_c = CommonScale(full, float(full.area))
    pty = Partiality("target", ratio)
    k_P = min(int(k), part.n_vertices - 1)
    k_F = pty.full_size(k_P, full.n_vertices - 1)
    kd = min(int(descriptor_k), part.n_vertices - 1)
    evd_P, phid_P = part_c.eigenbasis(kd)
    evd_F, phid_F = full_c.eigenbasis(pty.full_size(kd, full.n_vertices - 1))
    f, g = fspm_descriptors(evd_F, phid_F, evd_P, phid_P, part_c.mass, lm_full, lm_part)
    if geodesic and lm_part is not None and len(lm_part):
        fg, gg = geodesic_descriptors(part, full, lm_part, lm_full)
        norms = np.maximum(np.sqrt((part_c.mass[:, None] * gg**2).sum(axis=0)), 1e-12)
        w = float(geodesic) * math.sqrt(f.shape[1] / fg.shape[1])  # the two groups weigh geodesic : 1
        f, g = np.hstack([f, w * fg / norms]), np.hstack([g, w * gg / norms])
    ev_P, phi_P = evd_P[:k_P], phid_P[:, :k_P]
    ev_F, phi_F = evd_F[:k_F], phid_F[:, :k_F]
    a = phi_F.T @ (full_c.mass[:, None] * f)
    b = phi_P.T @ (part_c.mass[:, None] * g)
    res = fspm_fit(ev_F, ev_P, a, b, pty.ratio, **fit)
    return fspm_map(phi_F, phi_P, res.Q), res
