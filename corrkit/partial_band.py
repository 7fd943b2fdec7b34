"""The part's vertices near its cut, re-matched by geodesic distances to anchors inside (partial target).

A part's spectral functions see a boundary that the full shape does not have, so a spectral map of a
part is worst next to the cut. On 36 FAUST_r training plane cuts the product's IFM result had a
mean error of 46 (10⁻³ √area) within 0.05 √area of the cut against 14 beyond 0.3
(docs/studies/plane14.md). Geodesic distances from nearby points inside the part are intrinsic and
change little there: :func:`boundary_rematch` re-matches each vertex of that band to the full-shape
vertex whose distances to the nearest *anchors* (farthest-point samples of the part beyond the
band, matched by the map, and the landmarks) agree best with its own.
"""

from __future__ import annotations

import numpy as np

#: Width of the re-matched band along the cut, in square roots of the full body's area (the part's
#: area over the ratio). FAUST_r training plane cuts (36): 28.3 -> 27.5 at 0.05; 27.7 at 0.1.
BAND = 0.05
#: Anchors beyond the band (farthest-point samples), and how many of the nearest a band vertex uses.
ANCHORS = 48
NEAREST = 8
#: A band vertex's new match is searched within this many sqrt(area(full)) (Euclidean) of its current one:
#: the band's error is a few hundredths, and a wider search lets the mirror image of a point across
#: the anchors' front compete.
WINDOW = 0.1


def boundary_distance(shape) -> np.ndarray:
    """``(n,)`` edge-graph (Dijkstra) distance of every vertex of a mesh to its boundary (``inf``
    without a boundary); the graph is :func:`corrkit.map_scores.edge_graph`."""
    from scipy.sparse.csgraph import dijkstra

    from .geometry import boundary_vertices
    from .map_scores import edge_graph

    bnd = boundary_vertices(np.asarray(shape.faces), shape.n_vertices)
    if not len(bnd):
        return np.full(shape.n_vertices, np.inf)
    return dijkstra(edge_graph(shape), directed=False, indices=bnd, min_only=True)


def boundary_rematch(part, full, land: np.ndarray, ratio: float, lm_part: np.ndarray | None = None,
                     lm_full: np.ndarray | None = None, band: float = BAND, anchors: int = ANCHORS,
                     nearest: int = NEAREST, window: float = WINDOW) -> tuple[np.ndarray, int]:
    """``(land with the band re-matched, number of vertices re-matched)``; see the module docstring.

    ``land (n_part,)`` is the full-shape vertex of every part vertex (a mesh part, a mesh full shape);
    ``ratio`` the area ratio (the part's area over the full shape's); ``lm_*`` the landmarks (kept,
    and used as anchors). A band vertex ``x`` with nearest anchors ``a_k`` (geodesic on the part) gets
    the vertex ``y`` within ``window`` of ``land[x]`` that minimises
    ``sum_k ((d_F(f(a_k), y) - s d_P(a_k, x)) / (s d_P(a_k, x) + h))^2``, with ``s`` the median ratio
    of the anchors' pairwise distances on the two shapes and ``h`` the full shape's mean edge length:
    relative residuals, so the nearest anchors, whose distances the cut changes least, count most.
    Only anchors at a finite distance count; a band vertex that none reaches (a piece of the part lying
    wholly in the band) keeps its match and is not counted.
    Heat-method geodesics on both shapes (:func:`corrkit.geodesics.geodesic_solver`). Stops at a cancel
    (:func:`corrkit.cancel.checkpoint`: raises CancelledError within a cancelled block).
    """
    from .cancel import checkpoint
    from .geodesics import geodesic_solver
    from .geometry import farthest_point_sampling

    land = np.asarray(land, dtype=np.int64)
    lm_part = np.zeros(0, np.int64) if lm_part is None else np.asarray(lm_part, dtype=np.int64)
    lm_full = np.zeros(0, np.int64) if lm_full is None else np.asarray(lm_full, dtype=np.int64)
    unit_F = float(np.sqrt(full.area))
    unit_P = float(np.sqrt(part.area / min(max(float(ratio), 0.25), 1.0)))  # the full body's, in the part's units
    dist = boundary_distance(part)
    inside = np.flatnonzero(dist >= band * unit_P)
    todo = np.setdiff1d(np.flatnonzero(dist < band * unit_P), lm_part)
    if len(inside) < max(int(nearest), 4) or not len(todo):
        return land.copy(), 0
    checkpoint("partial target: re-matching the vertices near the cut")  # after IFM, before its last state
    picked = inside[farthest_point_sampling(part.vertices[inside], min(int(anchors), len(inside)), 0)]
    a_P = np.concatenate([lm_part, picked])
    a_F = np.concatenate([lm_full, land[picked]])
    D_P = geodesic_solver(part, for_matching=True).distances(a_P)  # (A, n_part)
    checkpoint()
    D_F = geodesic_solver(full, for_matching=True).distances(a_F)  # (A, n_full)
    checkpoint()
    pair_P, pair_F = D_P[:, a_P], D_F[:, a_F]
    ok = (pair_P > 0.1 * unit_P) & np.isfinite(pair_P) & np.isfinite(pair_F)
    s = float(np.median(pair_F[ok] / pair_P[ok])) if ok.any() else 1.0
    h = float(full.mean_edge_length)
    out = land.copy()
    V_F = full.vertices
    k = min(int(nearest), len(a_P))
    unreached = 0
    for start in range(0, len(todo), 64):
        checkpoint()
        xs = todo[start:start + 64]
        dP = s * D_P[:, xs]  # (A, c)
        near = np.argsort(dP, axis=0)[:k]  # (k, c)
        for c, x in enumerate(xs):
            rows = near[:, c]
            rows = rows[np.isfinite(dP[rows, c])]  # an anchor in another piece of the part says nothing
            if not len(rows):  # a piece without anchors (all of it in the band): keep the map's match
                unreached += 1
                continue
            cand = np.flatnonzero(np.linalg.norm(V_F - V_F[land[x]], axis=1) < window * unit_F)
            want = dP[rows, c][:, None]
            with np.errstate(invalid="ignore"):  # an infinite D_F (another piece of the full shape): no candidate
                cost = (((D_F[rows][:, cand] - want) / (want + h)) ** 2).sum(axis=0)
            if np.isfinite(cost).any():
                out[x] = cand[int(np.nanargmin(np.where(np.isfinite(cost), cost, np.nan)))]
            else:
                unreached += 1
    return out, int(len(todo)) - unreached
