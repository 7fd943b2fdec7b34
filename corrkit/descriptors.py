"""Point descriptors: WKS, HKS, their landmark-centred versions, and features read from a file.

The array functions (:func:`wks`, :func:`hks`, :func:`landmark_wks`, :func:`landmark_hks`) take the
eigenpairs of a shape, ``evals (k,)`` ascending and ``evecs (n, k)`` A-orthonormal, and return an
``(n, d)`` array with one column per energy / time (and landmark).

The ``descriptor`` plugins (:func:`wks_descriptor`, :func:`hks_descriptor`,
:func:`file_descriptor`; manifest in ``plugins/descriptors.py``) take a
:class:`~corrkit.shape.Shape` and optional landmarks (``(l,)`` cleaned vertex indices) and return
``(n, d)`` per-vertex features over its cleaned vertices, unnormalised. They use the shape's
unit-area eigenbasis (:meth:`~corrkit.shape.Shape.eigenbasis`), so the WKS energies, HKS times and
landmark kernels do not depend on the units of the mesh: scaling a shape leaves its descriptors
unchanged (up to rounding).
"""

from __future__ import annotations

import os
import weakref
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import DescriptorError

if TYPE_CHECKING:
    from .shape import Shape


def _wks_filters(evals: np.ndarray, n_energies: int, variance: float,
                 bounds: tuple[float, float] | None = None) -> np.ndarray:
    """Gaussian band filters ``(n_energies, k)`` on log-eigenvalues, each summing to one.

    ``bounds``: the log-energy range (default: ``log lambda_2`` to ``log lambda_k`` of ``evals``).
    """
    lam = np.maximum(evals, 0)
    positive = lam > 1e-12 * max(lam.max(), 1e-300)
    loglam = np.log(np.where(positive, lam, 1.0))
    lo, hi = (loglam[positive].min(), loglam[positive].max()) if bounds is None else bounds
    energies = np.linspace(lo, hi, n_energies)
    spacing = (hi - lo) / max(n_energies - 1, 1)
    sigma = variance * spacing if spacing > 0 else 1.0
    filt = np.exp(-((energies[:, None] - loglam[None, :]) ** 2) / (2 * sigma**2))
    filt[:, ~positive] = 0.0  # skip the constant eigenfunction (lambda_1 = 0)
    filt /= np.maximum(filt.sum(axis=1, keepdims=True), 1e-300)
    return filt


def wks(evals: np.ndarray, evecs: np.ndarray, n_energies: int = 100, variance: float = 7.0,
        bounds: tuple[float, float] | None = None) -> np.ndarray:
    """Wave kernel signature (Aubry, Schlickewei & Cremers 2011).

    Log-energies ``e_t`` evenly spaced between ``log lambda_2`` and ``log lambda_k`` (the zero
    eigenvalue is skipped), ``sigma = variance * spacing``. Column t is
    ``sum_i phi_i(x)^2 exp(-(e_t - log lambda_i)^2 / 2 sigma^2)``, normalised by the sum of the
    filter weights. ``bounds`` fixes the log-energy range instead (so two shapes share energies).
    Returns ``(n, n_energies)``.
    """
    filt = _wks_filters(evals, n_energies, variance, bounds)
    return (evecs**2) @ filt.T


def landmark_wks(
    evals: np.ndarray, evecs: np.ndarray, landmarks: np.ndarray, n_energies: int = 20, variance: float = 7.0,
    bounds: tuple[float, float] | None = None,
) -> np.ndarray:
    """WKS kernels centred at landmark vertices: ``sum_i phi_i(x) phi_i(l) w_t(lambda_i)``.

    Returns ``(n, len(landmarks) * n_energies)``, grouped by landmark (landmark-major order), so
    the same column of two shapes refers to the same landmark and energy. ``bounds``: as :func:`wks`.
    """
    filt = _wks_filters(evals, n_energies, variance, bounds)  # (T, k)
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


_GLOBAL_KERNELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _same_memory(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two arrays view the same memory with the same layout (so hold the same values)."""
    return (a.shape == b.shape and a.strides == b.strides and a.dtype == b.dtype
            and a.__array_interface__["data"][0] == b.__array_interface__["data"][0])


def _global_kernels(shape, kernels, evals: np.ndarray, evecs: np.ndarray, n_descriptors: int,
                    subsample: int) -> np.ndarray:
    """``kernels(evals, evecs, n_descriptors)[:, ::subsample]``, cached per shape (read-only).

    The landmark-free columns do not change when a landmark is edited, yet every re-fit of the
    initial map asked for them (6-13 ms per shape at 5k vertices). A cached value is used only
    while ``evals`` are bit-identical and ``evecs`` is a view of the very memory it was computed
    from (the entry keeps that view, so the memory cannot be reused; eigenbases are never written
    in place), so it cannot go stale.
    """
    entry = _GLOBAL_KERNELS.setdefault(shape, {})
    key = (kernels, int(n_descriptors), int(subsample))
    hit = entry.get(key)
    if hit is not None and np.array_equal(hit[0], evals) and _same_memory(hit[1], evecs):
        return hit[2]
    out = np.ascontiguousarray(kernels(evals, evecs, n_descriptors)[:, ::subsample])
    out.flags.writeable = False
    entry[key] = (np.array(evals, copy=True), evecs, out)
    return out


def _spectral_descriptor(shape, landmarks, kernels, landmark_kernels, descriptor_k: int, n_descriptors: int,
                         subsample: int, landmark_energies: int) -> np.ndarray:
    evals, evecs = shape.eigenbasis(descriptor_k)
    parts = [_global_kernels(shape, kernels, evals, evecs, n_descriptors, subsample)]
    if landmarks is not None and len(landmarks):
        parts.append(landmark_kernels(evals, evecs, landmarks, landmark_energies))
    return np.hstack(parts)


def wks_descriptor(shape: Shape, landmarks: np.ndarray | None = None, descriptor_k: int = 100, n_descriptors: int = 100,
                   subsample: int = 5, landmark_energies: int = 16) -> np.ndarray:
    """WKS of ``shape`` (every ``subsample``-th of ``n_descriptors`` energies), plus landmark kernels.

    Computed from ``descriptor_k`` eigenpairs; each landmark adds ``landmark_energies``
    landmark-centred WKS kernels (:func:`landmark_wks`). Returns ``(n, d)``.
    """
    return _spectral_descriptor(shape, landmarks, wks, landmark_wks, descriptor_k, n_descriptors, subsample,
                                landmark_energies)


def hks_descriptor(shape: Shape, landmarks: np.ndarray | None = None, descriptor_k: int = 100, n_descriptors: int = 100,
                   subsample: int = 5, landmark_energies: int = 16) -> np.ndarray:
    """HKS of ``shape`` (every ``subsample``-th of ``n_descriptors`` times), plus landmark heat kernels.

    As :func:`wks_descriptor` with :func:`hks` and :func:`landmark_hks`. Returns ``(n, d)``.
    """
    return _spectral_descriptor(shape, landmarks, hks, landmark_hks, descriptor_k, n_descriptors, subsample,
                                landmark_energies)


def descriptor_path(shape: Shape, template: str) -> Path:
    """The feature file of ``shape`` named by ``template`` (see :func:`file_descriptor`)."""
    stem = shape.path.stem if shape.path is not None else shape.name
    try:
        name = template.format(stem=stem)
    except (KeyError, IndexError, ValueError) as exc:
        raise DescriptorError(f"descriptor_file template {template!r} is not valid ({exc})",
                              fix="Use {stem} for the mesh file's name without extension, "
                                  "e.g. 'features/{stem}.npy'.") from None
    path = Path(os.path.expanduser(name))
    if not path.is_absolute() and shape.path is not None:
        path = shape.path.parent / path
    return path


def read_vertex_features(path: str | os.PathLike, n_file_vertices: int) -> np.ndarray:
    """A per-vertex feature array ``(n_file_vertices, d)`` float64 from a ``.npy`` file, validated.

    Rows are the mesh file's vertices in file order (0-based); a 1-D array is one feature.
    Raises :class:`~corrkit.errors.DescriptorError` for a missing or unreadable file, a wrong
    number of rows or dimensions, no columns, a non-numeric type, or NaN/infinite values.
    """
    path = Path(path)
    fix = (f"Save one row per vertex of the mesh file, in the file's vertex order: an array of shape "
           f"({n_file_vertices}, features), e.g. numpy.save(path, features).")
    if not os.path.lexists(path):
        raise DescriptorError("descriptor file not found", path=path,
                              fix=f"{fix} Or point descriptor_file at it (a path template with {{stem}}).")
    from .inputs import check_input_file

    check_input_file(path, "descriptor file", DescriptorError, "mesh")  # a regular file, within the mesh limit
    try:
        features = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise DescriptorError(f"cannot read a .npy array ({exc})", path=path, fix=fix) from None
    if not isinstance(features, np.ndarray):
        raise DescriptorError("holds several arrays (an .npz archive), not one .npy array", path=path, fix=fix)
    if features.dtype.kind not in "biuf":
        raise DescriptorError(f"holds {features.dtype} values, not real numbers", path=path, fix=fix)
    if features.ndim == 1:
        features = features[:, None]
    if features.ndim != 2:
        raise DescriptorError(f"has shape {features.shape}, not (vertices, features)", path=path, fix=fix)
    if len(features) != n_file_vertices:
        raise DescriptorError(f"has {len(features)} rows but the mesh file has {n_file_vertices} vertices",
                              path=path, fix=fix)
    if features.shape[1] == 0:
        raise DescriptorError("has no feature columns", path=path, fix=fix)
    features = np.asarray(features, dtype=np.float64)
    bad = ~np.isfinite(features)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DescriptorError(f"contains NaN or infinite values ({int(bad.sum())} entries; the first at vertex "
                              f"{int(row)}, feature {int(col)}, 0-based)", path=path,
                              fix="Recompute the features, or replace the missing values.")
    return features


def file_descriptor(shape: Shape, landmarks: np.ndarray | None = None, descriptor_file: str = "{stem}.npy",
                    descriptor_k: int = 100, landmark_energies: int = 16) -> np.ndarray:
    """Per-vertex features from a ``.npy`` file (e.g. learned ones), plus landmark WKS kernels.

    ``descriptor_file`` names each shape's file: ``{stem}`` becomes the mesh file's name without
    its extension (the shape's name for a shape without a file), and a relative path is taken
    from the mesh's folder; the default ``{stem}.npy`` reads ``tr_reg_080.npy`` beside
    ``tr_reg_080.off``. The file holds an ``(n_file, d)`` array with one row per vertex of the
    mesh *file* in its order (:func:`read_vertex_features`); the rows are taken for the cleaned
    vertices through ``shape.clean_to_file``. Each landmark adds ``landmark_energies``
    landmark-centred WKS kernels from ``descriptor_k`` eigenpairs, so landmarks still constrain
    the map. Returns ``(n, d [+ l * landmark_energies])``.
    """
    features = read_vertex_features(descriptor_path(shape, descriptor_file), shape.n_file_vertices)
    features = features[np.asarray(shape.clean_to_file, dtype=np.int64)]
    if landmarks is None or not len(landmarks):
        return features
    evals, evecs = shape.eigenbasis(descriptor_k)
    return np.hstack([features, landmark_wks(evals, evecs, landmarks, landmark_energies)])
