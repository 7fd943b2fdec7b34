"""Evaluation of correspondences: geodesic error, CQC/AUC, smoothness, coverage.

Conventions (as everywhere in corrkit, see :mod:`corrkit.maps`): ``M`` (also called X) is the
source with m vertices, ``N`` (also called Y) the target with n vertices, and a pointwise map is an
int array ``p2p`` of length n with ``p2p[j]`` = the source vertex matched to target vertex j.

Ground truth is given as two aligned index arrays ``gt_source`` and ``gt_target`` of length k
(cleaned vertex indices): line ``k`` says that ``gt_source[k]`` on M and ``gt_target[k]`` on N are
the same point. The error at line k is the geodesic distance *on the source* between
``gt_source[k]`` and ``p2p[gt_target[k]]``, divided by ``sqrt(area(M))`` (the usual FAUST_r
protocol).

The geodesic distances (heat method, all-pairs cache) live in :mod:`corrkit.geodesics`; its public
names are also importable from here, where ``docs/library.md`` has long listed them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from .geodesics import (  # noqa: F401 - the public path of the geodesic solvers (docs/library.md)
    GEODESIC_CACHE_VERSION,
    HeatGeodesics,
    all_pairs_geodesics,
    geodesic_cache_dir,
    geodesic_distances_from,
    geodesic_solver,
)

DEFAULT_CQC_MAX = 0.25


# ---------------------------------------------------------------------------------------------
# Geodesic error, CQC / PCK
# ---------------------------------------------------------------------------------------------


def geodesic_errors(
    p2p: np.ndarray,
    gt_source: np.ndarray,
    gt_target: np.ndarray,
    source: Any = None,
    distances: Any = None,
    area: float | None = None,
) -> np.ndarray:
    """Normalised geodesic error at every ground-truth line, ``(k,)``.

    ``p2p`` is ``(n,)`` (target vertex -> source vertex). Line k's error is
    ``d_M(gt_source[k], p2p[gt_target[k]]) / sqrt(area(M))``. Distances on the source come from
    ``distances``: an ``(m, m)`` all-pairs array, or a :class:`HeatGeodesics`; if omitted, the
    cached :func:`all_pairs_geodesics` of ``source`` (a ``Shape``) is used. ``area`` defaults to
    ``source.area``. A line whose target vertex is unmatched (``-1`` in a partial map) gets NaN.
    """
    p2p = np.asarray(p2p, dtype=np.int64)
    gt_source = np.asarray(gt_source, dtype=np.int64)
    gt_target = np.asarray(gt_target, dtype=np.int64)
    if gt_source.shape != gt_target.shape:
        raise ValueError("gt_source and gt_target must have the same length")
    if area is None:
        if source is None:
            raise ValueError("give the source shape or its area")
        area = float(source.area)
    if distances is None:
        if source is None:
            raise ValueError("give the source shape or a distance matrix")
        distances = all_pairs_geodesics(source)
    matched = p2p[gt_target]
    unmatched = matched < 0
    matched = np.maximum(matched, 0)  # the -1 lines are set to NaN below
    if isinstance(distances, HeatGeodesics):
        uniq, inv = np.unique(gt_source, return_inverse=True)
        rows = distances.distances(uniq)
        d = rows[inv, matched]
    else:
        d = np.array(distances[gt_source, matched], dtype=np.float64)
    if unmatched.any():
        d = np.where(unmatched, np.nan, d)
    return d / np.sqrt(area)


def mean_geodesic_error(
    p2p: np.ndarray,
    gt_source: np.ndarray,
    gt_target: np.ndarray,
    source: Any = None,
    distances: Any = None,
    area: float | None = None,
) -> float:
    """Mean of :func:`geodesic_errors` (the standard FAUST_r error, unit: sqrt(area) of the source)
    over the matched lines (NaN when none is)."""
    e = geodesic_errors(p2p, gt_source, gt_target, source, distances, area)
    return float(np.nanmean(e)) if np.isfinite(e).any() else float("nan")


def per_vertex_error(errors: np.ndarray, gt_target: np.ndarray, n_target: int) -> np.ndarray:
    """Spread per-line errors onto target vertices, ``(n_target,)``; NaN where there is no ground truth.

    A target vertex on several lines gets their mean. Public API: the per-vertex error that the
    app's error colours show, from :func:`geodesic_errors` of the same lines.
    """
    errors = np.asarray(errors, dtype=np.float64)
    gt_target = np.asarray(gt_target, dtype=np.int64)
    total = np.bincount(gt_target, weights=errors, minlength=n_target)
    count = np.bincount(gt_target, minlength=n_target)
    out = np.full(n_target, np.nan)
    hit = count > 0
    out[hit] = total[hit] / count[hit]
    return out


def cqc_curve(
    errors: np.ndarray, thresholds: np.ndarray | None = None, max_threshold: float = DEFAULT_CQC_MAX
) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative match curve (CQC / PCK): the fraction of errors ``<= tau`` for each threshold.

    ``thresholds`` default to 101 values evenly spaced in ``[0, max_threshold]`` (errors in units
    of sqrt(area)). Returns ``(thresholds, fractions)``, fractions non-decreasing in ``[0, 1]``.
    """
    errors = np.sort(np.asarray(errors, dtype=np.float64).ravel())
    if thresholds is None:
        thresholds = np.linspace(0.0, max_threshold, 101)
    thresholds = np.asarray(thresholds, dtype=np.float64)
    if len(errors) == 0:
        return thresholds, np.zeros_like(thresholds)
    frac = np.searchsorted(errors, thresholds, side="right") / len(errors)
    return thresholds, frac


def cqc_auc(errors: np.ndarray, max_threshold: float = DEFAULT_CQC_MAX) -> float:
    """Area under the CQC curve on ``[0, max_threshold]``, normalised to ``[0, 1]``.

    Computed exactly: ``(1/T) * integral_0^T P(e <= tau) dtau = mean(max(T - e, 0)) / T``. A perfect
    map scores 1; a map with every error ``>= T`` scores 0.
    """
    errors = np.asarray(errors, dtype=np.float64).ravel()
    if len(errors) == 0:
        return float("nan")
    return float(np.mean(np.clip(max_threshold - errors, 0.0, None)) / max_threshold)


# ---------------------------------------------------------------------------------------------
# Map quality without ground truth
# ---------------------------------------------------------------------------------------------


def dirichlet_smoothness(
    p2p: np.ndarray, source_vertices: np.ndarray, W_target: sp.spmatrix, source_area: float
) -> float:
    """Scale-invariant Dirichlet energy of the source coordinates pulled back to the target.

    ``E = trace(X^T W_N X) / (2 area(M))`` with ``X = V_M[p2p]`` (``(n, 3)``) and ``W_N`` the
    target's cotangent stiffness matrix. The denominator is the Dirichlet energy of M's own
    coordinate functions, which is exactly ``2 area(M)`` for a piecewise-linear surface (the
    tangential gradients of x, y, z have squared norms summing to 2 in every triangle). So the
    identity map, and any map between isometric copies that is exact, scores 1; rougher maps score
    more. The value is invariant to scaling either shape. Caveat: a map collapsing large regions
    scores *less* than 1; read it together with :func:`coverage`.
    """
    p2p = np.asarray(p2p, dtype=np.int64)
    matched = p2p >= 0
    if not matched.all():  # a partial map: the energy on the matched target vertices only
        W_target = sp.csr_matrix(W_target)[matched][:, matched]
        p2p = p2p[matched]
        W_target = W_target - sp.diags(np.asarray(W_target.sum(axis=1)).ravel())
    X = np.asarray(source_vertices, dtype=np.float64)[p2p]
    energy = float(np.einsum("ij,ij->", X, W_target @ X))
    return energy / (2.0 * float(source_area))


def map_smoothness(p2p: np.ndarray, source: Any, target: Any) -> float:
    """:func:`dirichlet_smoothness` for ``Shape`` objects (``p2p``: target -> source)."""
    return dirichlet_smoothness(p2p, source.vertices, target.laplacian[0], source.area)


def coverage(p2p: np.ndarray, n_source: int, source_mass: np.ndarray | None = None) -> float:
    """Fraction of the source covered by the image of ``p2p`` (target -> source).

    Without ``source_mass``: (number of distinct source vertices hit) / ``n_source``. With it
    (``(m,)`` lumped vertex areas): the area fraction of the hit vertices.
    """
    hit = np.zeros(int(n_source), dtype=bool)
    p2p = np.asarray(p2p, dtype=np.int64)
    hit[p2p[p2p >= 0]] = True  # -1: no counterpart
    if source_mass is None:
        return float(hit.mean())
    mass = np.asarray(source_mass, dtype=np.float64)
    return float(mass[hit].sum() / mass.sum())


def bijectivity(p2p: np.ndarray, n_source: int) -> float:
    """How close ``p2p`` (target -> source) is to a bijection, in ``[0, 1]``.

    Defined as (number of distinct source vertices hit) / ``min(n, m)``: 1 exactly when the map
    is as bijective as the vertex counts allow (injective if ``n <= m``, surjective if
    ``n >= m``); ``1 - value`` is the fraction of the best possible image that is lost to
    collisions. For two meshes of one shape with equal vertex counts it is 1 iff the map is a
    permutation. See :func:`roundtrip_error` when maps in both directions are available.
    """
    p2p = np.asarray(p2p, dtype=np.int64)
    return float(len(np.unique(p2p)) / min(len(p2p), int(n_source)))


def roundtrip_error(
    p2p_NM: np.ndarray, p2p_MN: np.ndarray, distances_N: np.ndarray, area_N: float
) -> tuple[float, float]:
    """Cycle consistency of a pair of maps: ``(mean error, fraction of exact returns)``.

    ``p2p_NM`` is ``(n,)`` target -> source and ``p2p_MN`` is ``(m,)`` source -> target. Target
    vertex j goes to ``p2p_MN[p2p_NM[j]]``; its error is the geodesic distance on N back to j
    (``distances_N``: ``(n, n)``) over ``sqrt(area_N)``.
    """
    j = np.arange(len(p2p_NM))
    back = np.asarray(p2p_MN, dtype=np.int64)[np.asarray(p2p_NM, dtype=np.int64)]
    d = np.asarray(distances_N[j, back], dtype=np.float64) / np.sqrt(area_N)
    return float(d.mean()), float((back == j).mean())


def evaluate_map(
    p2p: np.ndarray,
    source: Any,
    target: Any,
    gt_source: np.ndarray | None = None,
    gt_target: np.ndarray | None = None,
    distances: Any = None,
    max_threshold: float = DEFAULT_CQC_MAX,
) -> dict[str, float]:
    """All scalar metrics of one map (``p2p``: target -> source) as a dict.

    Keys: ``smoothness``, ``coverage``, ``coverage_area``, ``bijectivity`` and, with ground truth,
    ``mean``, ``median``, ``max``, ``auc`` (errors in units of sqrt(area(source))).
    """
    out: dict[str, float] = {
        "smoothness": map_smoothness(p2p, source, target),
        "coverage": coverage(p2p, source.n_vertices),
        "coverage_area": coverage(p2p, source.n_vertices, source.mass),
        "bijectivity": bijectivity(p2p, source.n_vertices),
    }
    if gt_source is not None and gt_target is not None:
        err = geodesic_errors(p2p, gt_source, gt_target, source=source, distances=distances)
        out.update(
            mean=float(err.mean()),
            median=float(np.median(err)),
            max=float(err.max()),
            auc=cqc_auc(err, max_threshold),
        )
    return out
