"""Spectral point descriptors: WKS, HKS and their landmark-centred versions.

All functions take the eigenpairs of a shape, ``evals (k,)`` ascending and ``evecs (n, k)``
A-orthonormal, and return an ``(n, d)`` array with one column per energy / time (and landmark).
"""

from __future__ import annotations

import numpy as np


def _wks_filters(evals: np.ndarray, n_energies: int, variance: float) -> np.ndarray:
    """Gaussian band filters ``(n_energies, k)`` on log-eigenvalues, each summing to one."""
    lam = np.maximum(evals, 0)
    positive = lam > 1e-12 * max(lam.max(), 1e-300)
    loglam = np.log(np.where(positive, lam, 1.0))
    lo, hi = loglam[positive].min(), loglam[positive].max()
    energies = np.linspace(lo, hi, n_energies)
    spacing = (hi - lo) / max(n_energies - 1, 1)
    sigma = variance * spacing if spacing > 0 else 1.0
    filt = np.exp(-((energies[:, None] - loglam[None, :]) ** 2) / (2 * sigma**2))
    filt[:, ~positive] = 0.0  # skip the constant eigenfunction (lambda_1 = 0)
    filt /= np.maximum(filt.sum(axis=1, keepdims=True), 1e-300)
    return filt


def wks(evals: np.ndarray, evecs: np.ndarray, n_energies: int = 100, variance: float = 7.0) -> np.ndarray:
    """Wave kernel signature (Aubry, Schlickewei & Cremers 2011).

    Log-energies ``e_t`` evenly spaced between ``log lambda_2`` and ``log lambda_k`` (the zero
    eigenvalue is skipped), ``sigma = variance * spacing``. Column t is
    ``sum_i phi_i(x)^2 exp(-(e_t - log lambda_i)^2 / 2 sigma^2)``, normalised by the sum of the
    filter weights. Returns ``(n, n_energies)``.
    """
    filt = _wks_filters(evals, n_energies, variance)
    return (evecs**2) @ filt.T


def landmark_wks(
    evals: np.ndarray, evecs: np.ndarray, landmarks: np.ndarray, n_energies: int = 20, variance: float = 7.0
) -> np.ndarray:
    """WKS kernels centred at landmark vertices: ``sum_i phi_i(x) phi_i(l) w_t(lambda_i)``.

    Returns ``(n, len(landmarks) * n_energies)``, grouped by landmark (landmark-major order), so
    the same column of two shapes refers to the same landmark and energy.
    """
    filt = _wks_filters(evals, n_energies, variance)  # (T, k)
    landmarks = np.asarray(landmarks, dtype=np.int64)
    at_l = evecs[landmarks]  # (l, k)
    weights = at_l[:, None, :] * filt[None, :, :]  # (l, T, k)
    return evecs @ weights.reshape(-1, evecs.shape[1]).T


def _hks_times(evals: np.ndarray, n_times: int) -> np.ndarray:
    lam = evals[evals > 1e-12 * max(evals.max(), 1e-300)]
    tmin, tmax = 4 * np.log(10) / lam.max(), 4 * np.log(10) / lam.min()
    return np.geomspace(tmin, tmax, n_times)


def hks(evals: np.ndarray, evecs: np.ndarray, n_times: int = 100) -> np.ndarray:
    """Heat kernel signature (Sun, Ovsjanikov & Guibas 2009).

    ``sum_i exp(-lambda_i t) phi_i(x)^2`` for ``n_times`` times log-spaced between
    ``4 ln 10 / lambda_k`` and ``4 ln 10 / lambda_2``, each column scaled by
    ``1 / sum_i exp(-lambda_i t)`` (scale-invariant across times). Returns ``(n, n_times)``.
    """
    times = _hks_times(evals, n_times)
    filt = np.exp(-np.outer(times, evals))
    filt /= filt.sum(axis=1, keepdims=True)
    return (evecs**2) @ filt.T


def landmark_hks(evals: np.ndarray, evecs: np.ndarray, landmarks: np.ndarray, n_times: int = 20) -> np.ndarray:
    """Heat kernels centred at landmarks, ``(n, len(landmarks) * n_times)`` landmark-major."""
    times = _hks_times(evals, n_times)
    filt = np.exp(-np.outer(times, evals))
    filt /= filt.sum(axis=1, keepdims=True)
    at_l = evecs[np.asarray(landmarks, dtype=np.int64)]
    weights = at_l[:, None, :] * filt[None, :, :]
    return evecs @ weights.reshape(-1, evecs.shape[1]).T


def normalize_columns(desc: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Scale every column to unit L2(A) norm, ``sqrt(sum_i a_i f_i^2) = 1``."""
    norms = np.sqrt((mass[:, None] * desc**2).sum(axis=0))
    return desc / np.maximum(norms, 1e-300)
