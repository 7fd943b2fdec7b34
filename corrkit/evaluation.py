"""Evaluation of correspondences: geodesic distances, geodesic error, CQC/AUC, smoothness, coverage.

Conventions (as everywhere in corrkit, see :mod:`corrkit.maps`): ``M`` (also called X) is the
source with m vertices, ``N`` (also called Y) the target with n vertices, and a pointwise map is an
int array ``p2p`` of length n with ``p2p[j]`` = the source vertex matched to target vertex j.

Ground truth is given as two aligned index arrays ``gt_source`` and ``gt_target`` of length k
(cleaned vertex indices): line ``k`` says that ``gt_source[k]`` on M and ``gt_target[k]`` on N are
the same point. The error at line k is the geodesic distance *on the source* between
``gt_source[k]`` and ``p2p[gt_target[k]]``, divided by ``sqrt(area(M))`` (the usual FAUST_r
protocol).

Geodesic distances use the heat method (Crane, Weischedel & Wardetzky, "Geodesics in heat",
ACM TOG 2013): one backward-Euler heat step ``(A + t W) u = delta_s``, the normalised negative
gradient ``X = -grad u / |grad u|`` per face, and a Poisson solve ``W phi = div X``. Both matrices
are factorised once per shape, and many sources are solved together (multi right-hand-side).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

GEODESIC_CACHE_VERSION = "heat-v1"
DEFAULT_CQC_MAX = 0.25


# ---------------------------------------------------------------------------------------------
# Heat-method geodesics
# ---------------------------------------------------------------------------------------------


class HeatGeodesics:
    """Reusable heat-method geodesic solver for one triangle mesh (Crane et al. 2013).

    Factorises ``A + t W`` (heat step) and ``W`` with one vertex pinned per connected component
    (Poisson step) once, at construction; then :meth:`distances` solves for many sources at once.

    Parameters
    ----------
    V, F : ``(n, 3)`` float vertex positions and ``(f, 3)`` int triangles.
    t_factor : the heat time is ``t = t_factor * h^2`` with ``h`` the mean edge length (the
        paper's choice is ``t_factor = 1``).
    boundary : ``"neumann"`` (default) uses the Neumann heat solution; ``"mixed"`` averages the
        Neumann and Dirichlet ones on meshes with a boundary, as the paper suggests. On the flat
        grid of the tests, Neumann was the more accurate (mean relative error 1.6% against 1.9%),
        hence the default. Closed meshes are unaffected.
    W, A : optional precomputed cotangent stiffness and lumped mass (e.g. ``Shape.laplacian``).
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        t_factor: float = 1.0,
        boundary: str = "neumann",
        W: sp.spmatrix | None = None,
        A: sp.spmatrix | None = None,
    ):
        from .geometry import (
            boundary_vertices,
            connected_components,
            cotan_laplacian,
            gradient_operator,
            mean_edge_length,
        )
        from .spectral import spd_lu

        if boundary not in ("mixed", "neumann"):
            raise ValueError(f"boundary must be 'mixed' or 'neumann', got {boundary!r}")
        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        n = self.n = len(self.V)
        if W is None or A is None:
            W, A = cotan_laplacian(self.V, self.F)
        W = sp.csr_matrix(W)
        mass = np.asarray(A.diagonal() if sp.issparse(A) else A, dtype=np.float64).ravel()
        self.G, self.face_area = gradient_operator(self.V, self.F)
        h = mean_edge_length(self.V, self.F)
        heat = self._factorise(W, mass, self.G, self.face_area, float(t_factor) * h * h)
        # Dirichlet heat step (u = 0 on the boundary), averaged with the Neumann one.
        self._interior = None
        bnd = boundary_vertices(self.F, n)
        if boundary == "mixed" and len(bnd):
            interior = np.setdiff1d(np.arange(n), bnd)
            if len(interior):
                self._interior = interior
                self._heat_dirichlet = spd_lu(heat[interior][:, interior])
        self._pin_components(W, connected_components(n, self.F))

    def _factorise(self, W: sp.csr_matrix, mass: np.ndarray, G: sp.csr_matrix, weights: np.ndarray,
                   t: float) -> sp.csc_matrix:
        """Set the gradient ``G`` (``(3 s, n)`` for ``s`` gradient samples with ``weights (s,)``), the
        heat time ``t`` and the heat step's factorisation; returns ``A + t W``."""
        from .spectral import spd_lu

        self.G = G
        self._GT_area = (G.T @ sp.diags(np.repeat(weights, 3))).tocsr()
        self.t = float(t)
        heat = (sp.diags(mass) + self.t * W).tocsc()
        self._heat = spd_lu(heat)
        return heat

    def _pin_components(self, W: sp.csr_matrix, component: np.ndarray) -> None:
        """Poisson step: pin one vertex per connected component (phi = 0 there) and factorise."""
        from .spectral import spd_lu

        self.component = component
        _, pinned = np.unique(self.component, return_index=True)
        self._n_components = len(pinned)
        self._free = np.setdiff1d(np.arange(self.n), pinned)
        self._poisson = spd_lu(W[self._free][:, self._free]) if len(self._free) else None

    def _heat_solve(self, rhs: np.ndarray) -> np.ndarray:
        u = self._heat.solve(rhs)
        if self._interior is not None:
            ud = np.zeros_like(u)
            ud[self._interior] = self._heat_dirichlet.solve(np.ascontiguousarray(rhs[self._interior]))
            u = 0.5 * (u + ud)
        return u

    def distances(self, sources: Sequence[int] | np.ndarray, chunk: int | None = None) -> np.ndarray:
        """Geodesic distances from each source vertex to every vertex.

        ``sources`` is ``(s,)`` vertex indices; returns ``(s, n)`` float64 with ``[i, v]`` the
        distance from ``sources[i]`` to ``v`` (0 at the source, ``inf`` on other connected
        components). Sources are solved ``chunk`` at a time (default: about 64 MB per work array).
        """
        sources = np.atleast_1d(np.asarray(sources, dtype=np.int64))
        n, nf = self.n, self.G.shape[0] // 3  # gradient samples: faces, or points of a cloud
        if len(sources) and (sources.min() < 0 or sources.max() >= n):
            raise IndexError("source vertex index out of range")
        if chunk is None:
            chunk = max(1, min(1024, int(8_000_000 // max(3 * nf, 1))))
        out = np.empty((len(sources), n))
        for start in range(0, len(sources), chunk):
            src = sources[start : start + chunk]
            c = len(src)
            rhs = np.zeros((n, c))
            rhs[src, np.arange(c)] = 1.0
            u = np.ascontiguousarray(self._heat_solve(rhs))  # row-major: fast CSR @ dense
            grad = (self.G @ u).reshape(nf, 3, c)
            norm = np.sqrt(np.einsum("fdc,fdc->fc", grad, grad))
            tiny = norm <= 1e-300
            any_tiny = bool(tiny.any())  # (rare: skip two masked writes over every chunk)
            if any_tiny:
                norm[tiny] = 1.0
            grad /= -norm[:, None, :]
            if any_tiny:
                grad[np.broadcast_to(tiny[:, None, :], grad.shape)] = 0.0
            div = self._GT_area @ grad.reshape(3 * nf, c)
            phi = np.zeros((n, c))
            if self._poisson is not None:
                phi[self._free] = self._poisson.solve(np.ascontiguousarray(div[self._free]))
            phi -= phi[src, np.arange(c)][None, :]
            np.maximum(phi, 0.0, out=phi)
            if self._n_components > 1:
                phi[self.component[:, None] != self.component[src][None, :]] = np.inf
            out[start : start + c] = phi.T
        return out


def _as_V_F(shape_or_V_F: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    if hasattr(shape_or_V_F, "vertices") and hasattr(shape_or_V_F, "faces"):
        return shape_or_V_F.vertices, shape_or_V_F.faces, shape_or_V_F
    V, F = shape_or_V_F
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64), None


def geodesic_solver(shape_or_V_F: Any, t_factor: float = 1.0, boundary: str = "neumann",
                    for_matching: bool = False) -> HeatGeodesics:
    """A :class:`HeatGeodesics` for a ``Shape`` (reusing its Laplacian) or a ``(V, F)`` pair.

    A point-cloud ``Shape`` gets a :class:`corrkit.pointcloud.PointCloudGeodesics` (the heat method
    on its robust Laplacian with tangent-plane gradients), on the Laplacian distances are measured
    on (:attr:`corrkit.shape.Shape.measure_laplacian`) unless ``for_matching``: the matching's own
    geodesics (landmark terms, partial starts) run on the matching Laplacian, whose agreement weights
    lengthen them. On a mesh the two are the same.
    """
    V, F, shape = _as_V_F(shape_or_V_F)
    if shape is not None and getattr(shape, "is_point_cloud", False):
        from .pointcloud import PointCloudGeodesics

        W, A = shape.laplacian if for_matching else shape.measure_laplacian
        return PointCloudGeodesics(V, shape.normals, W, A, t_factor=t_factor)
    if shape is not None:
        W, A = shape.laplacian
        return HeatGeodesics(V, F, t_factor=t_factor, boundary=boundary, W=W, A=A)
    return HeatGeodesics(V, F, t_factor=t_factor, boundary=boundary)


def geodesic_distances_from(
    shape_or_V_F: Any, sources: Sequence[int] | np.ndarray, t_factor: float = 1.0, boundary: str = "neumann"
) -> np.ndarray:
    """Heat-method geodesic distances ``(len(sources), n)`` from each source vertex to all vertices.

    ``shape_or_V_F`` is a :class:`corrkit.shape.Shape` or a ``(V, F)`` pair. For repeated queries
    on one shape build a :func:`geodesic_solver` once instead.
    """
    return geodesic_solver(shape_or_V_F, t_factor=t_factor, boundary=boundary).distances(sources)


def all_pairs_geodesics(
    shape_or_V_F: Any,
    symmetric: bool = True,
    use_cache: bool = True,
    t_factor: float = 1.0,
    chunk: int | None = None,
    max_vertices: int = 40_000,
) -> np.ndarray:
    """All-pairs heat-method geodesic distances ``(n, n)`` float32, cached on disk.

    With ``symmetric`` (default) the result is ``(D + D.T) / 2``, which averages the two one-sided
    heat solutions and is more accurate than either. For a ``Shape``, the matrix is cached as a
    float32 ``.npy`` under ``<corrkit cache>/geodesic/`` keyed by ``Shape.content_key`` and the
    settings, written atomically (temporary file + ``os.replace``); a corrupt or mismatched file
    is ignored and recomputed. ``CORRKIT_NO_CACHE=1`` disables the cache. Meshes above
    ``max_vertices`` raise ``ValueError`` (the matrix would need ``4 n^2`` bytes); use
    :func:`geodesic_solver` for the rows you need instead.
    """
    V, F, shape = _as_V_F(shape_or_V_F)
    n = len(V)
    if n > max_vertices:
        raise ValueError(
            f"all-pairs geodesics of {n} vertices would need {4 * n * n / 1e9:.1f} GB; "
            "use geodesic_solver(...).distances(sources) for the sources you need"
        )
    path = None
    if use_cache and shape is not None:
        directory = geodesic_cache_dir()
        if directory is not None:
            tag = f"{GEODESIC_CACHE_VERSION}_t{t_factor:g}_{'sym' if symmetric else 'raw'}"
            if getattr(shape, "is_point_cloud", False):
                tag += "_measure"  # the cloud's measuring Laplacian, not the matching one (the content key's)
            path = directory / f"{shape.content_key}_{tag}.npy"
            found = _load_matrix(path, n)
            if found is not None:
                return found
    solver = geodesic_solver(shape if shape is not None else (V, F), t_factor=t_factor)
    D = np.empty((n, n), dtype=np.float32)
    step = chunk or max(1, min(1024, int(8_000_000 // max(3 * max(len(F), n), 1))))
    for start in range(0, n, step):
        D[start : start + step] = solver.distances(np.arange(start, min(n, start + step)), chunk=step)
    if symmetric:
        D += D.T.copy()
        D *= 0.5
    if path is not None:
        _store_matrix(path, D)
    return D


def geodesic_cache_dir() -> Path | None:
    """Directory of the all-pairs geodesic cache (beside the eigenbasis cache), or None if disabled."""
    from .spectral import cache_dir

    eig = cache_dir()
    return None if eig is None else eig.parent / "geodesic"


def _load_matrix(path: Path, n: int) -> np.ndarray | None:
    if not path.is_file():
        return None
    try:
        D = np.load(path, allow_pickle=False)
        if D.shape == (n, n) and D.dtype == np.float32 and not np.isnan(D[:: max(1, n // 50)]).any():
            return D
    except Exception:
        pass
    try:
        path.unlink()
    except OSError:
        pass
    return None


def _store_matrix(path: Path, D: np.ndarray) -> None:
    """Write a distance matrix atomically (:mod:`corrkit.atomicio`); failures are ignored (a cache)."""
    from .atomicio import save_npy
    from .errors import CorrkitError

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_npy(path, D)
    except (OSError, CorrkitError):
        pass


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
