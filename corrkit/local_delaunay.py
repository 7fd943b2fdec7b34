"""Every point's one ring in the Delaunay triangulation of its neighbours, for all points at once.

The robust point-cloud Laplacian (Sharp & Crane 2020, section 5.7) triangulates each point's
neighbourhood in its tangent plane and keeps the triangles at the point. Done point by point with
``scipy.spatial.Delaunay`` that is a Python loop of one Qhull call per point (about 10x the time of
the ``robust-laplacian`` package at 5,000 points). Only the triangles at the centre are needed,
and those follow from a classical duality, which vectorises over all points:

*Neighbour* ``j`` *of the centre (at the origin) is a Delaunay neighbour exactly when its
inversion* ``q_j = p_j / |p_j|^2`` *is a vertex of the convex hull of the inverted points* (and of
the origin, when the centre lies on the hull of its neighbourhood). A circle through the origin
and ``p_j`` maps to a line through ``q_j``; an empty circle to a supporting line.

The hull of points sorted by angle around the origin is found by removing, all at once and
repeatedly, every vertex that does not turn left (a reflex vertex of a star-shaped polygon lies
inside the triangle of the origin and its two neighbours, so it is never a hull vertex). The one
ring is then the consecutive pairs of hull vertices; when the centre is on the hull of its
neighbourhood (an angular gap of at least pi), the pair across the gap is no triangle.
"""

from __future__ import annotations

import numpy as np


def _neighbour_alive(alive: np.ndarray, forward: bool) -> np.ndarray:
    """For every column, the column of the next (``forward``) or previous alive entry of its row,
    cyclically; ``(n, m)`` integer. Rows with no alive entry give arbitrary columns."""
    n, m = alive.shape
    cols = np.arange(2 * m)
    twice = np.concatenate([alive, alive], axis=1)
    if forward:
        mark = np.where(twice, cols, 2 * m)
        nxt = np.minimum.accumulate(mark[:, ::-1], axis=1)[:, ::-1]  # first alive column >= c
        return nxt[:, 1: m + 1] % m  # strictly after c, wrapping round
    mark = np.where(twice, cols, -1)
    prv = np.maximum.accumulate(mark, axis=1)  # last alive column <= c
    return prv[:, m - 1: 2 * m - 1] % m  # strictly before c (columns m..2m-1 stand for 0..m-1)


def local_delaunay_faces(uv: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The one-ring triangles of every centre in the Delaunay triangulation of its neighbours.

    ``uv (n, k, 2)`` are the neighbours' tangent-plane coordinates relative to their centre (the
    centre is the origin), ``valid (n, k)`` marks the neighbours to use. Returns ``(rows, a, b)``,
    one entry per triangle: the centre's row and the two neighbour columns (into ``uv``'s second
    axis) that form a triangle with the centre. Rows with fewer than two valid neighbours get no
    triangle; so do neighbours that coincide with their centre. On points in general position this
    is the one ring of ``scipy.spatial.Delaunay`` (Qhull); on cocircular points, where the
    Delaunay triangulation is not unique, it may be another valid one.
    """
    uv = np.asarray(uv, dtype=np.float64)
    n, k, _ = uv.shape
    r2 = np.einsum("nkd,nkd->nk", uv, uv)
    valid = np.asarray(valid, dtype=bool) & (r2 > 0)
    angle = np.where(valid, np.arctan2(uv[..., 1], uv[..., 0]), np.inf)
    order = np.argsort(angle, axis=1, kind="stable")  # valid neighbours first, by angle
    count = valid.sum(axis=1)
    ang = np.take_along_axis(angle, order, axis=1)
    ang = np.where(np.isfinite(ang), ang, 0.0)  # the invalid tail takes no part in the gaps
    # The widest angular gap between consecutive valid neighbours (cyclic) decides whether the
    # centre lies on the hull of its neighbourhood; the rows are rotated to start after it.
    cols = np.arange(k)
    last = np.maximum(count - 1, 0)
    nxt_ang = np.where(cols[None, :] < last[:, None], np.roll(ang, -1, axis=1), 0.0)
    first = ang[:, :1]
    nxt_ang = np.where(cols[None, :] == last[:, None], first + 2 * np.pi, nxt_ang)
    gap = np.where(cols[None, :] <= last[:, None], nxt_ang - ang, -np.inf)
    widest = np.argmax(gap, axis=1)
    on_hull = gap[np.arange(n), widest] >= np.pi
    safe = np.maximum(count, 1)[:, None]
    src = np.where(cols[None, :] < count[:, None], (widest[:, None] + 1 + cols[None, :]) % safe, cols[None, :])
    order = np.take_along_axis(order, src, axis=1)
    alive = cols[None, :] < count[:, None]
    # Inverted points, and one more column: the origin, a hull vertex of centres on the hull.
    q = np.take_along_axis(uv / np.maximum(r2, 1e-300)[..., None], order[..., None], axis=1)
    q = np.concatenate([q, np.zeros((n, 1, 2))], axis=1)
    alive = np.concatenate([alive, on_hull[:, None]], axis=1)
    origin = np.zeros(k + 1, dtype=bool)
    origin[k] = True
    active = np.flatnonzero(count > 2)  # rows that may still have a reflex vertex
    while len(active):
        sub, qa = alive[active], q[active]
        rows = np.arange(len(active))[:, None]
        prv, nxt = _neighbour_alive(sub, False), _neighbour_alive(sub, True)
        a, b = qa - qa[rows, prv], qa[rows, nxt] - qa
        turn = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
        reflex = sub & ~origin & (turn <= 0) & (sub.sum(axis=1) > 3)[:, None]
        changed = reflex.any(axis=1)
        alive[active] = sub & ~reflex
        active = active[changed]
    nxt = _neighbour_alive(alive, True)
    tri = alive & ~origin & ~origin[nxt] & (count >= 2)[:, None] & (nxt != np.arange(k + 1))
    r, c = np.nonzero(tri)
    a_col, b_col = order[r, c], order[r, nxt[r, c]]
    # Two neighbours on one line through the centre make no triangle (Qhull refuses those too).
    ua, ub = uv[r, a_col], uv[r, b_col]
    area2 = ua[:, 0] * ub[:, 1] - ua[:, 1] * ub[:, 0]
    scale = np.einsum("td,td->t", ua, ua) + np.einsum("td,td->t", ub, ub)
    good = np.abs(area2) > 1e-12 * scale
    return r[good], a_col[good], b_col[good]
