"""Meyer tight wavelet frame on Laplace-Beltrami spectra, and the functional-map filter of Eq. (13).

The kernels follow the Meyer-type tight frame of Leonardi & Van De Ville, "Tight wavelet frames on
multislice graphs", IEEE TSP 2013, evaluated directly on eigenvalues (no graph object). With
``nu(x) = x^4 (35 - 84 x + 70 x^2 - 20 x^3)`` (``nu(0) = 0``, ``nu(1) = 1``) and the band edges
``a = 2/3, 2a, 4a``:

- scaling kernel ``h(x) = 1`` on ``[0, a]``, ``cos(pi/2 nu(x/a - 1))`` on ``[a, 2a]``, 0 beyond;
- wavelet kernel ``psi(x) = sin(pi/2 nu(x/a - 1))`` on ``[a, 2a]``, ``cos(pi/2 nu(x/(2a) - 1))`` on
  ``[2a, 4a]``, 0 elsewhere.

With ``L + 1`` filters (``n_scales``), filter 0 is ``h(s_0 lambda)`` and filter ``l >= 1`` is
``psi(s_l lambda)`` with ``s_0 = s_1 = 4 / (3 lambda_max) 2^(L-1)`` and ``s_l = s_1 / 2^(l-1)``
(the finest wavelet peaks exactly at ``lambda_max``). Consecutive kernels are sin/cos of the same
argument on each band, so ``sum_l g_l(lambda)^2 = 1`` on ``[0, lambda_max]`` (a Parseval frame,
paper Eq. 9). Beyond ``lambda_max`` the sum decays to 0 at ``2 lambda_max``.

:func:`wavelet_energy` is the energy of Eq. (6) that IFM and MWP minimise.

Paper: Liu et al., "Incremental functional maps based on multiscale spectral manifold wavelets",
The Visual Computer 2022, sections 3.2 and 4.2 (Eqs. 6 and 13, Appendix C).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_A = 2.0 / 3.0


def _nu(x: np.ndarray) -> np.ndarray:
    """Meyer's auxiliary polynomial on [0, 1], clipped outside (0 below, 1 above)."""
    x = np.clip(x, 0.0, 1.0)
    return x**4 * (35.0 - 84.0 * x + 70.0 * x**2 - 20.0 * x**3)


def meyer_scaling_kernel(x: np.ndarray) -> np.ndarray:
    """Meyer scaling (low-pass) kernel ``h(x)`` for ``x >= 0`` (1 on ``[0, 2/3]``, 0 beyond ``4/3``)."""
    x = np.abs(np.asarray(x, dtype=np.float64))
    out = np.zeros_like(x)
    out[x <= _A] = 1.0
    band = (x > _A) & (x < 2 * _A)
    out[band] = np.cos(0.5 * np.pi * _nu(x[band] / _A - 1.0))
    return out


def meyer_wavelet_kernel(x: np.ndarray) -> np.ndarray:
    """Meyer band-pass kernel ``psi(x)`` for ``x >= 0`` (support ``[2/3, 8/3]``, peak 1 at ``4/3``)."""
    x = np.abs(np.asarray(x, dtype=np.float64))
    # Both bands evaluated everywhere (nu clips outside [0, 1]), then selected: fewer, larger array
    # operations than masked assignments (the frames are rebuilt for every basis size).
    low = np.sin(0.5 * np.pi * _nu(x / _A - 1.0))
    high = np.cos(0.5 * np.pi * _nu(x / (2 * _A) - 1.0))
    return np.where(x <= _A, 0.0, np.where(x <= 2 * _A, low, np.where(x < 4 * _A, high, 0.0)))


def meyer_scales(lmax: float, n_scales: int = 7) -> np.ndarray:
    """Scales ``s_0 .. s_L`` (``L + 1 = n_scales``) adapted to ``lmax``, shape ``(n_scales,)``.

    ``s_0 = s_1 = 4/(3 lmax) 2^(L-1)`` (scaling function and coarsest wavelet) and
    ``s_l = 4/(3 lmax) 2^(L-l)`` for ``l >= 1``, so the finest wavelet peaks at ``lmax``.
    """
    n_scales = int(n_scales)
    if n_scales < 2:
        raise ValueError("a Meyer frame needs n_scales >= 2 (one scaling kernel and one wavelet)")
    lmax = float(lmax)
    if not np.isfinite(lmax) or lmax <= 0:
        raise ValueError(f"lmax must be positive, got {lmax}")
    L = n_scales - 1
    base = 4.0 / (3.0 * lmax)
    scales = base * 2.0 ** (L - np.arange(n_scales, dtype=np.float64))
    scales[0] = scales[1]
    return scales


def meyer_frame(evals: np.ndarray, n_scales: int = 7, lmax: float | None = None) -> np.ndarray:
    """Kernel values ``g_l(s_l lambda_i)``, shape ``(n_scales, k)``, for eigenvalues ``evals (k,)``.

    Row 0 is the scaling kernel, rows ``1..L`` the wavelets from coarse to fine. ``lmax`` defaults
    to ``max(evals)`` (the largest eigenvalue in use); a non-positive ``lmax`` (only the constant
    eigenfunction, ``lambda = 0``) gives the scaling kernel 1 and wavelets 0. The columns have unit
    norm for every ``lambda_i <= lmax`` (tight frame).
    """
    evals = np.asarray(evals, dtype=np.float64).ravel()
    if lmax is None:
        lmax = float(evals.max()) if len(evals) else 0.0
    frame = np.zeros((int(n_scales), len(evals)))
    if lmax <= 0:
        if n_scales < 2:
            raise ValueError("a Meyer frame needs n_scales >= 2 (one scaling kernel and one wavelet)")
        frame[0] = np.where(evals <= 0, 1.0, 0.0)
        return frame
    scales = meyer_scales(lmax, n_scales)
    lam = np.maximum(evals, 0.0)
    frame[0] = meyer_scaling_kernel(scales[0] * lam)
    frame[1:] = meyer_wavelet_kernel(scales[1:, None] * lam[None, :])  # all wavelets at once
    return frame


def frame_energy(frame: np.ndarray) -> np.ndarray:
    """``G(lambda_i) = sum_l g_l(lambda_i)^2`` for every column of a frame, shape ``(k,)``.

    Public API: 1 on ``[0, lmax]`` for a tight frame (paper Eq. 9), a check of any frame built here.
    """
    return np.einsum("lk,lk->k", frame, frame)


def filter_mask(frame_N: np.ndarray, frame_M: np.ndarray) -> np.ndarray:
    """Elementwise mask ``W[i, j] = sum_l g_N(s_l lambda_i) g_M(s_l lambda'_j)``, shape ``(k_N, k_M)``.

    ``frame_N`` is ``(L+1, k_N)`` (target), ``frame_M`` ``(L+1, k_M)`` (source), both from
    :func:`meyer_frame` with the same ``n_scales``. Because every ``g_l(s_l Lambda)`` is diagonal,
    ``sum_l g_N,l C g_M,l = W * C`` (paper Eq. 13 as a Hadamard product).
    """
    if frame_N.shape[0] != frame_M.shape[0]:
        raise ValueError("both frames need the same number of scales")
    return frame_N.T @ frame_M


def pair_mask(
    evals_N: np.ndarray, evals_M: np.ndarray, n_scales: int = 7,
    lmax_N: float | None = None, lmax_M: float | None = None,
) -> np.ndarray:
    """The ``(k_N, k_M)`` mask of Eq. (13) for two spectra, each frame adapted to its own ``lmax``.

    ``lmax_*`` default to the largest eigenvalue given (the paper's "largest eigenvalue in use").
    """
    return filter_mask(meyer_frame(evals_N, n_scales, lmax_N), meyer_frame(evals_M, n_scales, lmax_M))


def filter_fmap(
    C: np.ndarray, evals_M: np.ndarray, evals_N: np.ndarray, n_scales: int = 7,
    lmax_M: float | None = None, lmax_N: float | None = None,
) -> np.ndarray:
    """Filtered functional map ``sum_l g_N(s_l Lambda_N) C g_M(s_l Lambda_M)`` (Eq. 13), ``(k_N, k_M)``.

    ``C`` is ``(k_N, k_M)``; ``evals_M`` are the first ``k_M`` source eigenvalues and ``evals_N`` the
    first ``k_N`` target eigenvalues. Public API: Eq. (13) from the spectra alone, for filtering a
    functional map outside the refiners (they cache the frames and use :func:`filter_mask`).
    """
    kN, kM = C.shape
    return pair_mask(evals_N[:kN], evals_M[:kM], n_scales, lmax_N, lmax_M) * C


def wavelet_energy(
    C: np.ndarray, p2p: np.ndarray, pinv_M: np.ndarray, pinv_N: np.ndarray,
    frame_M: np.ndarray, frame_N: np.ndarray, gram_M: np.ndarray | None = None,
) -> float:
    """Energy of Eq. (6): ``sum_l ||C g_M,l Phi_M^+ - g_N,l Phi_N^+ Pi||_F^2``.

    ``C`` is ``(k_N, k_M)``, ``p2p (n,)`` target -> source, ``pinv_M (k_M, m)`` and ``pinv_N (k_N,
    n)`` the pseudo-inverses (``Phi^T A`` for a full basis), ``frame_*`` the ``(L+1, k)`` kernel
    values; ``gram_M`` optionally ``pinv_M pinv_M^T`` precomputed (it does not depend on the map).
    Expanded into ``k x k`` products, so nothing of size ``k x m`` is formed per scale.
    """
    from .threads import matmul

    m = pinv_M.shape[1]
    p2p = np.asarray(p2p)
    # (Phi_N^+ Pi)^T (m, k_N): column j of Phi_N^+ added into row p2p[j]. The pseudo-inverses are
    # best passed as transposes of row-major (m, k) arrays (the gathers then read whole rows).
    Pi_T = sp.csr_matrix((np.ones(len(p2p)), (p2p, np.arange(len(p2p)))), shape=(m, pinv_N.shape[1]))
    Ht = np.asarray(Pi_T @ pinv_N.T)
    FFt = matmul(pinv_M, pinv_M.T) if gram_M is None else gram_M
    HFt = matmul(pinv_N, pinv_M.T[p2p])  # (Phi_N^+ Pi)(Phi_M^+)^T
    KMM = frame_M.T @ frame_M
    W = frame_N.T @ frame_M
    GN = np.einsum("lk,lk->k", frame_N, frame_N)
    first = float(np.einsum("ab,ab,ab->", C.T @ C, FFt, KMM))
    cross = float(np.einsum("ab,ab,ab->", HFt, C, W))
    last = float(GN @ np.einsum("ia,ia->a", Ht, Ht))
    return first - 2.0 * cross + last
