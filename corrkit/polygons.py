"""Triangulating the polygons of a mesh file (quads and n-gons), in bounded time.

pymeshlab's polygon input hangs on some non-simple polygons (found by the fuzz tests: a pentagon
joining distant vertices never finished), so polygons are triangulated here: quads along their
shorter diagonal, larger polygons by ear clipping in the plane of their Newell normal (at most
:data:`MAX_EAR_CLIPPING` corners), with a fan from the first corner as the fallback for polygons
that are not simple once projected. Triangles keep the polygon's winding order.
"""

from __future__ import annotations

import numpy as np

#: Polygons with more corners are fanned (ear clipping is cubic in the corner count at worst).
MAX_EAR_CLIPPING = 64


def distinct_cycle(p: np.ndarray) -> np.ndarray:
    """A polygon's corners with consecutive repeats removed (including last == first)."""
    p = np.asarray(p, dtype=np.int64)
    keep = p != np.roll(p, 1)
    return p[keep] if keep.any() else p[:1]


def triangulate_polygons(V: np.ndarray, polygons: list[np.ndarray]) -> np.ndarray:
    """Triangles ``(t, 3)`` int64 covering ``polygons`` (lists of vertex indices into ``V``).

    Repeated consecutive corners are dropped first; polygons with fewer than three distinct
    corners give no triangle.
    """
    V = np.asarray(V, dtype=np.float64)
    out: list[np.ndarray] = []
    quads = []
    for p in polygons:
        p = distinct_cycle(p)
        if len(np.unique(p)) < 3:
            continue
        if len(p) == 3:
            out.append(p[None, :])
        elif len(p) == 4:
            quads.append(p)
        else:
            out.append(_ear_clip(V, p))
    if quads:
        out.append(_split_quads(V, np.array(quads)))
    return np.concatenate(out) if out else np.zeros((0, 3), np.int64)


def _split_quads(V: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Each quad ``a b c d`` as two triangles along its shorter diagonal."""
    d02 = np.linalg.norm(V[Q[:, 0]] - V[Q[:, 2]], axis=1)
    d13 = np.linalg.norm(V[Q[:, 1]] - V[Q[:, 3]], axis=1)
    use02 = d02 <= d13
    t1 = np.where(use02[:, None], Q[:, [0, 1, 2]], Q[:, [0, 1, 3]])
    t2 = np.where(use02[:, None], Q[:, [0, 2, 3]], Q[:, [1, 2, 3]])
    return np.concatenate([t1, t2])


def _fan(p: np.ndarray) -> np.ndarray:
    return np.stack([np.full(len(p) - 2, p[0]), p[1:-1], p[2:]], axis=1)


def _ear_clip(V: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Ear clipping of one polygon in the plane of its Newell normal; a fan if it is not simple."""
    if len(p) > MAX_EAR_CLIPPING:
        return _fan(p)
    P = V[p]
    nxt = np.roll(P, -1, axis=0)
    normal = np.array([np.sum((P[:, 1] - nxt[:, 1]) * (P[:, 2] + nxt[:, 2])),
                       np.sum((P[:, 2] - nxt[:, 2]) * (P[:, 0] + nxt[:, 0])),
                       np.sum((P[:, 0] - nxt[:, 0]) * (P[:, 1] + nxt[:, 1]))])
    length = np.linalg.norm(normal)
    if not np.isfinite(length) or length == 0:
        return _fan(p)
    normal /= length
    helper = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    q = np.stack([P @ u, P @ w], axis=1)  # counter-clockwise around the normal
    idx = list(range(len(p)))
    tris = []
    while len(idx) > 3:
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if _cross(q[a], q[b], q[c]) <= 0:
                continue  # reflex or flat corner
            others = [j for j in idx if j not in (a, b, c)]
            if others and _inside(q[others], q[a], q[b], q[c]).any():
                continue
            tris.append((p[a], p[b], p[c]))
            del idx[k]
            break
        else:  # no ear: the projected polygon is not simple
            rest = np.array([p[j] for j in idx])
            return np.concatenate([np.array(tris, np.int64).reshape(-1, 3), _fan(rest)])
    tris.append(tuple(p[j] for j in idx))
    return np.array(tris, dtype=np.int64)


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _inside(pts: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Points inside or on the counter-clockwise triangle ``abc``."""
    def side(p, q, r):
        return (q[0] - p[0]) * (r[:, 1] - p[1]) - (q[1] - p[1]) * (r[:, 0] - p[0])

    return (side(a, b, pts) >= 0) & (side(b, c, pts) >= 0) & (side(c, a, pts) >= 0)
