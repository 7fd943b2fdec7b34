"""Vertex picking by ray casting (Qt-free).

:class:`Picker` casts rays with ``open3d.t.geometry.RaycastingScene`` (built on first use) and
returns the vertex of the hit triangle nearest to the hit point. (The inverse of a map, used to
find a source pick's match, is :func:`corrkit.export.inverse_p2p`.)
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
