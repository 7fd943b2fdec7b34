"""Test and benchmark data made from a shape: partial cuts and point clouds, with their ground truth.

Every function takes arrays (``V (n, 3)``, ``F (f, 3)``) and a seed, and returns the derived shape
with an index map to the original, so a ground truth of the original carries over:

- :func:`cut_by_plane` and :func:`cut_holes` keep part of a mesh; ``kept[i]`` is the original vertex
  of the cut's vertex ``i``;
- :func:`vertex_cloud` is the vertices without faces (``kept`` is the identity);
- :func:`resample_surface` draws random points on the surface with Gaussian noise; ``nearest[i]`` is
  the original vertex nearest to sample ``i`` before the noise (its ground truth).

Nothing is written to disk: benchmarks and tests make the data when they need it.
"""

from __future__ import annotations

import numpy as np


def _submesh(V: np.ndarray, F: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The faces with all corners in ``keep (n,) bool``, restricted to its largest component."""
    from .geometry import connected_components

    faces = F[keep[F].all(axis=1)]
    used = np.zeros(len(V), dtype=bool)
    used[faces.ravel()] = True
    labels = connected_components(len(V), faces)
    sizes = np.bincount(labels[used], minlength=labels.max() + 1)
    largest = labels == int(np.argmax(sizes))
    faces = faces[largest[faces[:, 0]]]
    kept = np.flatnonzero(largest & used)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[kept] = np.arange(len(kept))
    return V[kept], remap[faces], kept


def _area(V: np.ndarray, F: np.ndarray) -> float:
    from .geometry import face_areas

    return float(face_areas(V, F).sum())


def _cut_to_fraction(V: np.ndarray, F: np.ndarray, score: np.ndarray,
                     fraction: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the vertices of ``score`` below a threshold chosen (bisection) so the kept area is ``fraction``."""
    total = _area(V, F)
    lo, hi = float(score.min()), float(score.max())
    best = None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        cut = _submesh(V, F, score <= mid)
        got = _area(cut[0], cut[1]) / total if len(cut[1]) else 0.0
        if best is None or abs(got - fraction) < abs(best[0] - fraction):
            best = (got, cut)
        if got < fraction:
            lo = mid
        else:
            hi = mid
        if abs(got - fraction) < 2e-3:
            break
    return best[1]


def cut_by_plane(V: np.ndarray, F: np.ndarray, fraction: float, seed: int = 0,
                 direction: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The part of a mesh on one side of a plane, holding ``fraction`` of its area.

    The plane's normal is ``direction`` or a random unit vector drawn with ``seed``; its offset is
    found by bisection so that the largest connected piece left has ``fraction`` of the area
    (within 0.2 % where the mesh's resolution allows). Returns ``(V_cut, F_cut, kept)``.
    """
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3) if direction is None else np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    return _cut_to_fraction(V, F, np.asarray(V, dtype=np.float64) @ d, fraction)


def cut_holes(V: np.ndarray, F: np.ndarray, fraction: float, holes: int = 3,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with ``holes`` geodesic balls removed, keeping ``fraction`` of its area.

    Centres are random vertices (``seed``), at least a fifth of the shape's diameter apart when
    possible; the balls share one radius, found by bisection on the area left (the largest
    connected piece is kept). Distances are heat-method geodesics (:mod:`corrkit.evaluation`).
    Returns ``(V_cut, F_cut, kept)``.
    """
    from .geodesics import geodesic_distances_from

    rng = np.random.default_rng(seed)
    n = len(V)
    first = int(rng.integers(n))
    centres = [first]
    D = geodesic_distances_from((V, F), [first])
    diameter = float(D.max())
    for _ in range(50 * holes):
        if len(centres) == holes:
            break
        c = int(rng.integers(n))
        if D[:, c].min() > 0.2 * diameter:
            centres.append(c)
            D = np.vstack([D, geodesic_distances_from((V, F), [c])])
    while len(centres) < holes:  # a small shape: farthest points instead
        c = int(D.min(axis=0).argmax())
        centres.append(c)
        D = np.vstack([D, geodesic_distances_from((V, F), [c])])
    # keep the vertices farther than r from every centre: score = -distance to the nearest centre
    return _cut_to_fraction(V, F, -D.min(axis=0), fraction)


def vertex_cloud(V: np.ndarray) -> np.ndarray:
    """The vertices of a mesh as a point cloud (a copy; the index map is the identity)."""
    return np.array(V, dtype=np.float64, copy=True)


def resample_surface(V: np.ndarray, F: np.ndarray, count: int = 5000, noise: float = 0.005,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` random points on a mesh surface with Gaussian noise, and their nearest vertices.

    Points are uniform in area (a face drawn by area, then uniform barycentric coordinates);
    each coordinate gets noise of standard deviation ``noise * sqrt(area)``. ``nearest[i]`` is the
    mesh vertex nearest to point ``i`` *before* the noise (its ground truth). Different seeds give
    different samples. Returns ``(points (count, 3), nearest (count,) int64)``.
    """
    from scipy.spatial import cKDTree

    from .geometry import face_areas

    V = np.asarray(V, dtype=np.float64)
    rng = np.random.default_rng(seed)
    areas = face_areas(V, F)
    face = rng.choice(len(F), size=int(count), p=areas / areas.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    clean = np.einsum("nc,ncd->nd", bary, V[F[face]])
    nearest = cKDTree(V).query(clean)[1].astype(np.int64)
    sigma = float(noise) * np.sqrt(areas.sum())
    return clean + rng.normal(scale=sigma, size=clean.shape), nearest
