"""Geodesic distances on meshes by the heat method, with an on-disk cache of all-pairs matrices.

Geodesic distances use the heat method (Crane, Weischedel & Wardetzky, "Geodesics in heat",
ACM TOG 2013): one backward-Euler heat step ``(A + t W) u = delta_s``, the normalised negative
gradient ``X = -grad u / |grad u|`` per face, and a Poisson solve ``W phi = div X``. Both matrices
are factorised once per shape, and many sources are solved together (multi right-hand-side).
Point clouds get :class:`corrkit.pointcloud.PointCloudGeodesics` (:func:`geodesic_solver` chooses).
The geodesic errors of a map (:mod:`corrkit.evaluation`) are measured with these distances.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

GEODESIC_CACHE_VERSION = "heat-v1"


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
