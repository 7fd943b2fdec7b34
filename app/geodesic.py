"""Geodesic distances for the error read-outs, using the core when it provides them.

The core's heat-method solver (``corrkit.evaluation.geodesic_solver``, factorised once per shape
and kept on it) is used when that module exists; otherwise Dijkstra on the edge graph (an upper
bound of the true geodesic distance, good to a few percent on regular meshes).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def _edge_graph(shape):
    cached = getattr(shape, "_corrkit_app_edge_graph", None)
    if cached is not None:
        return cached
    import scipy.sparse as sp

    from corrkit.geometry import edges

    E = edges(shape.faces)
    w = np.linalg.norm(shape.vertices[E[:, 0]] - shape.vertices[E[:, 1]], axis=1)
    n = shape.n_vertices
    G = sp.coo_matrix((np.r_[w, w], (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])), shape=(n, n)).tocsr()
    shape._corrkit_app_edge_graph = G
    return G


def _heat_solver(shape):
    """The core's heat-method solver for ``shape`` (built once, kept on the shape), or None."""
    solver = getattr(shape, "_corrkit_app_heat", None)
    if solver is not None:
        return solver
    try:
        from corrkit.evaluation import geodesic_solver
    except ImportError:
        return None
    solver = geodesic_solver(shape)
    shape._corrkit_app_heat = solver
    return solver


def distances_from(shape, sources: np.ndarray) -> np.ndarray:
    """Geodesic distances ``(len(sources), n)`` from each source vertex to every vertex."""
    sources = np.asarray(sources, dtype=np.int64).ravel()
    solver = _heat_solver(shape)
    if solver is not None:
        return np.atleast_2d(np.asarray(solver.distances(sources), dtype=np.float64))
    from scipy.sparse.csgraph import dijkstra

    return np.atleast_2d(dijkstra(_edge_graph(shape), directed=False, indices=sources))


def pair_distances(
    shape,
    a: np.ndarray,
    b: np.ndarray,
    chunk: int = 64,
    progress: Callable[[float], None] | None = None,
) -> np.ndarray:
    """Geodesic distance on ``shape`` between vertices ``a[k]`` and ``b[k]``, shape ``(l,)``.

    Distances are computed from the unique vertices of ``a`` in chunks of ``chunk`` rows, so the
    memory stays at ``chunk * n`` floats; ``progress(fraction)`` is called after each chunk (it may
    raise to cancel).
    """
    a = np.asarray(a, dtype=np.int64).ravel()
    b = np.asarray(b, dtype=np.int64).ravel()
    out = np.empty(len(a))
    uniq, inverse = np.unique(a, return_inverse=True)
    for start in range(0, len(uniq), chunk):
        rows = distances_from(shape, uniq[start : start + chunk])
        sel = np.flatnonzero((inverse >= start) & (inverse < start + chunk))
        out[sel] = rows[inverse[sel] - start, b[sel]]
        if progress is not None:
            progress(min(1.0, (start + chunk) / max(len(uniq), 1)))
    return out
