"""Vertex picking by ray casting, and the inverse of a pointwise map (Qt-free).

:class:`Picker` casts rays with ``open3d.t.geometry.RaycastingScene`` (built on first use) and
returns the vertex of the hit triangle nearest to the hit point. :func:`inverse_map` gives, for
every source vertex, the target vertex that maps to it; where the map is not injective or not
onto, the nearest preimage (see its docstring).
"""

from __future__ import annotations

import numpy as np


class Picker:
    """Ray caster over one triangle mesh ``vertices (n, 3)``, ``faces (f, 3)``."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self._scene = None

    def _ensure(self):
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor(self.vertices.astype(np.float32)),
                o3d.core.Tensor(self.faces.astype(np.uint32)),
            )
            self._scene = scene
        return self._scene

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances along the rays ``(r,)`` (inf for a miss) and hit triangles ``(r,)`` (-1 for a miss)."""
        import open3d as o3d

        o = np.asarray(origins, dtype=np.float32).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
        rays = o3d.core.Tensor(np.ascontiguousarray(np.concatenate([o, d], axis=1)))
        ans = self._ensure().cast_rays(rays)
        t = ans["t_hit"].numpy().astype(np.float64)
        tri = ans["primitive_ids"].numpy().astype(np.int64)
        miss = ~np.isfinite(t)
        tri[miss] = -1
        return t, tri

    def pick(self, origin: np.ndarray, direction: np.ndarray) -> int | None:
        """Vertex of the first triangle hit by the ray that is nearest to the hit point, or None."""
        origin = np.asarray(origin, dtype=np.float64)
        direction = np.asarray(direction, dtype=np.float64)
        t, tri = self.cast(origin[None], direction[None])
        if tri[0] < 0:
            return None
        hit = origin + t[0] * direction
        corners = self.faces[tri[0]]
        d = np.linalg.norm(self.vertices[corners] - hit, axis=1)
        return int(corners[int(np.argmin(d))])

    def visible(self, eye: np.ndarray, points: np.ndarray, tolerance: float) -> np.ndarray:
        """True for each of ``points (l, 3)`` not hidden behind the surface as seen from ``eye``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros(0, bool)
        d = points - eye
        dist = np.linalg.norm(d, axis=1)
        d = d / np.maximum(dist, 1e-300)[:, None]
        t, _ = self.cast(np.broadcast_to(eye, points.shape), d)
        return t >= dist - tolerance


def inverse_map(p2p: np.ndarray, source_vertices: np.ndarray) -> np.ndarray:
    """For every source vertex ``i``, a target vertex ``j`` with ``p2p[j]`` equal or nearest to ``i``.

    ``p2p`` (length n_target) maps target vertices to source vertices. Where several target
    vertices map to ``i``, the one of them whose index comes first is taken (any is a valid
    preimage); where none does, the preimage of the image vertex nearest to ``i`` (Euclidean, on the
    source) is used, so a source pick always lands on the target. Returns ``(m,)`` int64.
    """
    from scipy.spatial import cKDTree

    p2p = np.asarray(p2p, dtype=np.int64)
    m = len(source_vertices)
    inv = np.full(m, -1, dtype=np.int64)
    # Reverse assignment so that the smallest target index wins for repeated source vertices.
    order = np.arange(len(p2p))[::-1]
    inv[p2p[order]] = order
    missing = np.flatnonzero(inv < 0)
    if len(missing):
        images = np.flatnonzero(inv >= 0)
        _, k = cKDTree(np.asarray(source_vertices)[images]).query(np.asarray(source_vertices)[missing])
        inv[missing] = inv[images[k]]
    return inv
