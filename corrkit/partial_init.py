"""Partial functional maps (Rodolà et al., CGF 2017): the initial map of a part against a full shape.

With ``P`` the part and ``F`` the full shape, ``C_PF`` (``k_F x k_P``, ``k_F = ceil(k_P / r)`` for the
area ratio ``r``) carries coefficients on ``P`` to coefficients on ``F``, and the part indicator
``eta`` on ``F`` is optimised jointly by alternating two steps (in the full shape's unit area):

- **C-step**: minimise ``sum_p w_p ||C a_p - b_p(eta)||^2 + w_lap ||C Lambda_P - Lambda_F C||^2 +
  w_slant ||S . C||^2`` with ``a_p = Phi_P^+ f_p`` the part's descriptors, ``b_p(eta) = Phi_F^+
  (eta f'_p)`` the full shape's descriptors restricted to the part (and rescaled to the part's
  norm), ``S`` the slanted-diagonal penalty (:func:`corrkit.partial.slanted_mask`) and ``w_p`` the
  iteratively reweighted least-squares weights of PFM's robust l2,1 data term. Row-separable: one
  ``k_P x k_P`` solve per row.
- **eta-step**: the map carries the part's indicator function ``1_P`` to ``Phi_F C Phi_P^+ 1_P`` on
  ``F``; ``eta`` keeps the region where it is largest, of area ``r area(F)`` (heat-smoothed, see
  :class:`corrkit.partial.PartIndicator`).

In corrkit's convention the returned ``C`` is ``(k_N, k_M)``: ``C_PF`` for a partial source,
``C_PF^T`` (the map from the full source to the part) for a partial target.
"""

from __future__ import annotations

import time

import numpy as np

from .maps import InitialMap, fmap_to_p2p
from .partial import Partiality, PartIndicator, common_scale, mark_unmatched, slanted_mask


def _fit_rows(a: np.ndarray, b: np.ndarray, col_w: np.ndarray, penalty: np.ndarray) -> np.ndarray:
    """``C`` (rows of ``b``) minimising ``sum_p col_w[p] ||C a_p - b_p||^2 + sum_ij penalty_ij C_ij^2``."""
    aw = a * col_w[None, :]
    gram = aw @ a.T  # (k_P, k_P)
    rhs = b @ aw.T  # (k_F, k_P)
    C = np.empty((b.shape[0], a.shape[0]))
    ridge = 1e-10 * max(np.trace(gram) / len(gram), 1e-12)
    for i in range(b.shape[0]):
        C[i] = np.linalg.solve(gram + np.diag(penalty[i] + ridge), rhs[i])
    return C


def common_wks(M, N, lm_M, lm_N, partiality: Partiality, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """WKS (and landmark WKS) of a partial pair on *one* energy grid, columns unit-normalised.

    The default WKS spreads its energies over each shape's own spectrum, but a part's spectrum is
    that of a smaller shape: its ``k``-th eigenvalue is near the full shape's ``k / r``-th. Here
    both shapes (in one scale, :class:`corrkit.partial.CommonScale`) use the log-energies between
    the full shape's ``lambda_2`` and the part's ``lambda_k`` (``k = descriptor_k``), the full shape
    with ``ceil(k / r)`` eigenpairs so that it covers them too.
    """
    from .descriptors import landmark_wks, normalize_columns, wks

    k = int(values.get("descriptor_k", 100))
    n_desc, sub = int(values.get("n_descriptors", 100)), int(values.get("subsample", 5))
    n_lm = int(values.get("landmark_energies", 16))
    part, full = partiality.split(M, N)
    ev_P, phi_P = part.eigenbasis(min(k, part.n_vertices))
    ev_F, phi_F = full.eigenbasis(partiality.full_size(k, full.n_vertices))
    bounds = (float(np.log(max(ev_F[1], 1e-300))), float(np.log(max(ev_P[-1], 1e-300))))
    out = []
    for shape, (ev, phi) in ((M, (ev_P, phi_P) if part is M else (ev_F, phi_F)),
                             (N, (ev_P, phi_P) if part is N else (ev_F, phi_F))):
        lm = lm_M if shape is M else lm_N
        parts = [wks(ev, phi, n_desc, bounds=bounds)[:, ::sub]]
        if lm is not None and len(lm):
            parts.append(landmark_wks(ev, phi, lm, n_lm, bounds=bounds))
        out.append(normalize_columns(np.hstack(parts), shape.mass))
    return out[0], out[1]


def partial_fit(part, full, desc_P: np.ndarray, desc_F: np.ndarray, partiality: Partiality, k: int,
                w_lap: float = 1e-2, w_slant: float = 1.0, iterations: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """``(C_PF (k_F, k_P), eta (n_F,) bool)`` by the alternation of the module docstring.

    ``part``/``full`` are shapes in one scale (:class:`corrkit.partial.CommonScale`); ``desc_*``
    their descriptors (same columns, unit-normalised on each shape).
    """
    k_P = min(int(k), part.n_vertices)
    k_F = partiality.full_size(k_P, full.n_vertices)
    ev_P, phi_P = part.eigenbasis(k_P)
    ev_F, phi_F = full.eigenbasis(k_F)
    mass_P, mass_F = part.mass, full.mass
    a = phi_P.T @ (mass_P[:, None] * desc_P)
    norms_P = np.sqrt((mass_P[:, None] * desc_P**2).sum(axis=0))
    scale = max(float(ev_F[-1]), 1e-12)
    lap = (ev_F[:, None] - ev_P[None, :]) ** 2 / scale**2
    penalty = w_lap * lap + w_slant * slanted_mask(k_F, k_P, k_F / k_P)
    indicator = PartIndicator(full, partiality.ratio)
    eta = indicator.mask
    one_P = phi_P.T @ mass_P  # coefficients of the part's indicator function
    col_w = np.ones(desc_P.shape[1])
    C = np.zeros((k_F, k_P))
    for _ in range(max(1, int(iterations))):
        masked = desc_F * eta[:, None]
        norms = np.sqrt((mass_F[:, None] * masked**2).sum(axis=0))
        masked *= (norms_P / np.maximum(norms, 1e-300))[None, :]
        b = phi_F.T @ (mass_F[:, None] * masked)
        for _irls in range(3):
            C = _fit_rows(a, b, col_w, penalty)
            residual = np.linalg.norm(C @ a - b, axis=0)
            col_w = 1.0 / np.maximum(residual, 1e-3 * max(float(residual.mean()), 1e-300))
        carried = phi_F @ (C @ one_P)  # the part's indicator carried to the full shape
        eta = indicator.update(np.maximum(carried, 0.0) * mass_F)
    return C, eta


def partial_initial_map(source, target, landmarks, partiality: Partiality, k: int, values: dict,
                        descriptor: str = "wks", w_lap: float = 1e-2, w_slant: float = 1.0,
                        iterations: int = 5) -> InitialMap:
    """The :class:`~corrkit.maps.InitialMap` of a partial pair (see the module docstring).

    ``landmarks`` are ``(l, 2)`` cleaned indices ``[source, target]``; ``values`` the descriptor
    plugin's parameters. ``info`` records ``partial`` (side and ratio) and ``indicator`` (the part
    of the full shape, bool over its vertices); a partial source's dense map is ``-1`` outside it.
    """
    from .initial import shape_descriptors

    t0 = time.perf_counter()
    M, N = common_scale(source, target, partiality)
    lm_M = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 0]
    lm_N = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    if descriptor == "wks":
        desc_M, desc_N = common_wks(M, N, lm_M, lm_N, partiality, values)
    else:
        desc_M = shape_descriptors(source, lm_M, descriptor, values)
        desc_N = shape_descriptors(target, lm_N, descriptor, values)
    t_desc = time.perf_counter() - t0
    if partiality.side == "source":
        C_PF, eta = partial_fit(M, N, desc_M, desc_N, partiality, k, w_lap, w_slant, iterations)
        C = C_PF
    else:
        C_PF, eta = partial_fit(N, M, desc_N, desc_M, partiality, k, w_lap, w_slant, iterations)
        C = C_PF.T.copy()
    kN, kM = C.shape
    phi_M, phi_N = M.eigenbasis(kM)[1], N.eigenbasis(kN)[1]
    marks = eta if partiality.side == "source" else None
    info = {"landmarks": landmarks, "descriptors": desc_M.shape[1], "indicator": eta,
            "partial": {"side": partiality.side, "ratio": partiality.ratio},
            "timings": {"descriptors": t_desc, "fit": time.perf_counter() - t0 - t_desc}}
    return InitialMap(C=C, info=info, dense=lambda: mark_unmatched(fmap_to_p2p(C, phi_M, phi_N, "adjoint"), marks))
