"""Initialisers: a small functional map from descriptors and landmarks."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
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


@dataclass
class FitTerms:
    """Everything the quadratic fit of :mod:`corrkit.fmap` needs for one pair, computed once.

    ``phi_*`` are the first ``k`` eigenfunctions, ``desc_*`` the ``(n, p)`` descriptors (unit
    L2(A) columns), ``coef_* = Phi^+ desc``, ``comm_*`` and ``orient_*`` the ``(p, k, k)``
    commutativity and orientation operator stacks scaled to a common norm (None when unused).
    """

    evals_M: np.ndarray
    evals_N: np.ndarray
    phi_M: np.ndarray
    phi_N: np.ndarray
    desc_M: np.ndarray
    desc_N: np.ndarray
    coef_M: np.ndarray
    coef_N: np.ndarray
    comm_M: np.ndarray | None
    comm_N: np.ndarray | None
    orient_M: np.ndarray | None
    orient_N: np.ndarray | None
    descriptor_seconds: float = 0.0


def fit_terms(source, target, landmarks: np.ndarray | None, k: int, descriptor: str, values: Mapping[str, Any],
              commutativity: bool = True, orientation: bool = True) -> FitTerms:
    """The descriptors, their spectral coefficients and operator stacks of one pair (see :class:`FitTerms`).

    ``landmarks`` is ``(l, 2)`` cleaned indices ``[source, target]`` or None; ``values`` goes to
    the descriptor plugin (:func:`shape_descriptors`).
    """
    from .fmap import multiplication_operators, orientation_operators

    lm_M = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 0]
    lm_N = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    t0 = time.perf_counter()
    desc_M = shape_descriptors(source, lm_M, descriptor, values)
    desc_N = shape_descriptors(target, lm_N, descriptor, values)
    t_desc = time.perf_counter() - t0
    ev_M, phi_M = source.eigenbasis(k)
    ev_N, phi_N = target.eigenbasis(k)
    coef_M = phi_M.T @ (source.mass[:, None] * desc_M)
    coef_N = phi_N.T @ (target.mass[:, None] * desc_N)
    comm_M = multiplication_operators(phi_M, source.mass, desc_M) if commutativity else None
    comm_N = multiplication_operators(phi_N, target.mass, desc_N) if commutativity else None
    orient_M = orientation_operators(source.vertices, source.faces, phi_M, desc_M) if orientation else None
    orient_N = orientation_operators(target.vertices, target.faces, phi_N, desc_N) if orientation else None
    if comm_M is not None:
        comm_M, comm_N = _common_scale(comm_M, comm_N)
    if orient_M is not None:
        orient_M, orient_N = _common_scale(orient_M, orient_N)
    return FitTerms(ev_M, ev_N, phi_M, phi_N, desc_M, desc_N, coef_M, coef_N, comm_M, comm_N, orient_M, orient_N,
                    t_desc)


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
    search: str = "auto",
    hypotheses: int = 32,
    seed: int = 0,
) -> InitialMap:
    """A ``k x k`` functional map from descriptors (+ landmarks), by one exact linear solve.

    ``landmarks`` is ``(l, 2)`` cleaned vertex indices ``[source, target]``. ``descriptor`` names a
    descriptor plugin (``wks``, ``hks``, ``file``, ...), which receives ``descriptor_k``,
    ``n_descriptors``, ``subsample``, ``landmark_energies`` and ``descriptor_file`` where it
    declares them (:func:`shape_descriptors`). See :mod:`corrkit.fmap` for the energy. The
    returned ``p2p`` is recovered by nearest neighbour in ZoomOut's (adjoint) form.

    ``search`` (``auto``: without landmarks only; ``on``; ``off``) fits ``hypotheses`` more maps
    with priors on the signs of the first eigenfunctions, refines each coarsely on farthest-point
    samples (``seed``) and keeps the best by ground-truth-free scores
    (:func:`corrkit.hypotheses.search_hypotheses`); the candidates and their scores are in
    ``info["search"]``.
    """
    from .fmap import fit_functional_map

    t0 = time.perf_counter()
    values = {"descriptor_k": descriptor_k, "n_descriptors": n_descriptors, "subsample": subsample,
              "landmark_energies": landmark_energies, "descriptor_file": descriptor_file}
    use_orient = orientation and w_orient > 0
    terms = fit_terms(source, target, landmarks, k, descriptor, values, w_comm > 0, use_orient)
    t_desc = terms.descriptor_seconds
    info: dict[str, Any] = {"landmarks": landmarks, "descriptors": terms.desc_M.shape[1]}
    if search not in ("auto", "on", "off"):
        from .errors import ParameterError

        raise ParameterError(f"search must be 'auto', 'on' or 'off', not {search!r}")
    if search == "on" or (search == "auto" and (landmarks is None or not len(landmarks))):
        from .hypotheses import DescriptorFit, search_hypotheses

        variant = {"w_desc": w_desc, "w_lap": w_lap, "w_comm": w_comm, "w_orient": w_orient if use_orient else 0.0}
        best, candidates, search_timings = search_hypotheses(source, target, DescriptorFit(terms), variant,
                                                             hypotheses, seed=seed)
        C = candidates[best].C0
        info["search"] = {"selected": best, "label": candidates[best].label,
                          "candidates": [c.summary() for c in candidates], "timings": search_timings}
    else:
        C = fit_functional_map(
            terms.evals_M, terms.evals_N, terms.coef_M, terms.coef_N, terms.comm_M, terms.comm_N, terms.orient_M,
            terms.orient_N, w_desc=w_desc, w_lap=w_lap, w_comm=w_comm, w_orient=w_orient if use_orient else 0.0,
        )
    info["timings"] = {"descriptors": t_desc, "fit": time.perf_counter() - t0 - t_desc}
    if "search" in info:
        info["timings"]["search"] = sum(info["search"]["timings"].values())
    phi_M, phi_N = terms.phi_M, terms.phi_N
    return InitialMap(C=C, info=info, dense=lambda: fmap_to_p2p(C, phi_M, phi_N, "adjoint"))
