"""Initialisers: a small functional map from descriptors and landmarks."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .maps import InitialMap, fmap_to_p2p


def shape_descriptors(shape, landmarks: np.ndarray | None, descriptor: str = "wks",
                      values: Mapping[str, Any] | None = None) -> np.ndarray:
    """Descriptor matrix ``(n, p)`` of the initial map, columns normalised to unit L2(A) norm.

    Runs the ``descriptor`` plugin named ``descriptor`` (looked up in the registry) on ``shape``
    with ``landmarks`` (``(l,)`` cleaned indices or None) and the entries of ``values`` it
    declares (:meth:`corrkit.registry.PluginSpec.shared_values`).
    """
    from .descriptors import normalize_columns
    from .registry import registry

    spec = registry().get("descriptor", descriptor)
    features = np.asarray(spec.load()(shape, landmarks, **spec.shared_values(values or {})), dtype=np.float64)
    if features.ndim != 2 or len(features) != shape.n_vertices:
        from .errors import DescriptorError

        raise DescriptorError(f"descriptor '{descriptor}' returned an array of shape {features.shape} for "
                              f"{shape.n_vertices} vertices", fix="A descriptor returns (vertices, features).")
    return normalize_columns(features, shape.mass)


def _common_scale(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale two operator stacks by one factor so their mean Frobenius norm is 1.

    Gradient-based operators are ~100x larger than multiplication operators; normalising makes
    the term weights comparable and independent of mesh scale and resolution.
    """
    scale = np.sqrt(0.5 * ((X**2).sum() / len(X) + (Y**2).sum() / len(Y)))
    return X / max(scale, 1e-300), Y / max(scale, 1e-300)


def descriptor_fmap(
    source,
    target,
    landmarks: np.ndarray | None = None,
    k: int = 30,
    descriptor: str = "wks",
    descriptor_k: int = 100,
    n_descriptors: int = 100,
    subsample: int = 5,
    landmark_energies: int = 16,
    w_desc: float = 1.0,
    w_lap: float = 1e-2,
    w_comm: float = 1.0,
    w_orient: float = 1.0,
    orientation: bool = True,
    descriptor_file: str = "{stem}.npy",
    partial: str = "auto",
    partial_ratio: float | None = None,
    w_slant: float = 1.0,
) -> InitialMap:
    """A ``k x k`` functional map from descriptors (+ landmarks), by one exact linear solve.

    ``landmarks`` is ``(l, 2)`` cleaned vertex indices ``[source, target]``. ``descriptor`` names a
    descriptor plugin (``wks``, ``hks``, ``file``, ...), which receives ``descriptor_k``,
    ``n_descriptors``, ``subsample``, ``landmark_energies`` and ``descriptor_file`` where it
    declares them (:func:`shape_descriptors`). See :mod:`corrkit.fmap` for the energy. The
    returned ``p2p`` is recovered by nearest neighbour in ZoomOut's (adjoint) form.

    ``partial`` (``auto``, ``off``, ``source``, ``target``; :mod:`corrkit.partial`): for a partial
    pair, the partial functional map of Rodolà et al. 2017 (:mod:`corrkit.partial_init`, slanted
    ``C`` with penalty weight ``w_slant``, the part indicator in ``info``) instead; the
    commutativity and orientation terms are not used there. Either way ``info["partial"]`` records
    the decision, which the refiners' ``partial="auto"`` follows.
    """
    from .fmap import fit_functional_map, multiplication_operators, shape_orientation_operators
    from .partial import detect_partiality

    lm_M = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 0]
    lm_N = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    t0 = time.perf_counter()
    values = {"descriptor_k": descriptor_k, "n_descriptors": n_descriptors, "subsample": subsample,
              "landmark_energies": landmark_energies, "descriptor_file": descriptor_file}
    found = detect_partiality(source, target, partial, partial_ratio)
    if found is not None:
        from .partial_init import partial_initial_map

        return partial_initial_map(source, target, landmarks, found, k, values, descriptor, w_lap, w_slant)
    desc_M = shape_descriptors(source, lm_M, descriptor, values)
    desc_N = shape_descriptors(target, lm_N, descriptor, values)
    t_desc = time.perf_counter() - t0
    ev_M, phi_M = source.eigenbasis(k)
    ev_N, phi_N = target.eigenbasis(k)
    coef_M = phi_M.T @ (source.mass[:, None] * desc_M)
    coef_N = phi_N.T @ (target.mass[:, None] * desc_N)
    comm_M = multiplication_operators(phi_M, source.mass, desc_M) if w_comm > 0 else None
    comm_N = multiplication_operators(phi_N, target.mass, desc_N) if w_comm > 0 else None
    use_orient = orientation and w_orient > 0
    orient_M = shape_orientation_operators(source, phi_M, desc_M) if use_orient else None
    orient_N = shape_orientation_operators(target, phi_N, desc_N) if use_orient else None
    if comm_M is not None:
        comm_M, comm_N = _common_scale(comm_M, comm_N)
    if orient_M is not None:
        orient_M, orient_N = _common_scale(orient_M, orient_N)
    C = fit_functional_map(
        ev_M, ev_N, coef_M, coef_N, comm_M, comm_N, orient_M, orient_N,
        w_desc=w_desc, w_lap=w_lap, w_comm=w_comm, w_orient=w_orient if use_orient else 0.0,
    )
    timings = {"descriptors": t_desc, "fit": time.perf_counter() - t0 - t_desc}
    return InitialMap(C=C, info={"landmarks": landmarks, "descriptors": desc_M.shape[1], "timings": timings,
                                 "partial": None},
                      dense=lambda: fmap_to_p2p(C, phi_M, phi_N, "adjoint"))

