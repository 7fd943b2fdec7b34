"""Point clouds in the 3D views: Open3D points of adjustable size and picking.

A shape without faces (a scan loaded as a point cloud, :mod:`corrkit.pointio`) is drawn as an
``open3d.geometry.PointCloud`` with normals (so the shaded mode lights it like a surface) and one
``RenderOption.point_size`` in pixels, shared by the view's renderer (:func:`clamp_point_size`).

Picking and visibility use the same ray caster as meshes (:class:`corrkit_app.picking.Picker`)
on a *splat surface*: every point becomes a small hexagon in its tangent plane, of radius
:data:`SPLAT_RADIUS` mean spacings, so neighbouring splats overlap and the cloud is a closed
surface for rays; a click picks the point nearest to where its ray hits. This keeps clicks
between points on the surface, and a point hidden behind the front of the cloud stays hidden.

Qt-free, like the renderer; everything that touches Open3D runs on the GUI thread.
"""

from __future__ import annotations

import numpy as np

from .picking import Picker

#: Point size (pixels) of a newly shown cloud, and the range the View menu's larger/smaller keeps to.
DEFAULT_POINT_SIZE = 4.0
POINT_SIZE_RANGE = (1.0, 20.0)
#: Splat radius for picking, in mean point spacings (over 0.5: neighbouring splats overlap).
SPLAT_RADIUS = 0.9
#: Corners of a splat (a hexagon: 6 triangles per point).
SPLAT_SIDES = 6


def clamp_point_size(size: float) -> float:
    """``size`` kept inside :data:`POINT_SIZE_RANGE`."""
    return float(min(max(float(size), POINT_SIZE_RANGE[0]), POINT_SIZE_RANGE[1]))


def fitted_point_size(camera, vertices: np.ndarray, spacing: float, cover: float = 1.3,
                      limit: float = 12.0) -> float:
    """Point size (pixels) that makes points ``cover`` times their mean ``spacing`` wide on screen at
    the cloud's centre through ``camera`` (an :class:`~corrkit_app.camera.OrbitCamera`), at most ``limit``.

    Smaller points leave gaps through which the back of the cloud shows (dark speckles when lit).
    """
    c = np.asarray(vertices, dtype=np.float64).mean(axis=0)
    px, _ = camera.project(np.stack([c, c + float(spacing) * camera.R[0]]))
    return clamp_point_size(min(cover * float(np.linalg.norm(px[1] - px[0])), limit))


def cloud_normals(vertices: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """Unit normals of a cloud: ``normals`` when given and valid, else PCA normals oriented outward
    (:func:`corrkit.pointcloud.estimate_normals`, as the core uses for matching)."""
    V = np.asarray(vertices, dtype=np.float64)
    if normals is not None:
        N = np.asarray(normals, dtype=np.float64)
        norm = np.linalg.norm(N, axis=1, keepdims=True) if N.shape == V.shape else None
        if norm is not None and (norm > 0).all() and np.isfinite(N).all():
            return N / norm
    from corrkit.pointcloud import estimate_normals

    return estimate_normals(V)


def point_cloud_geometry(vertices: np.ndarray, colors: np.ndarray, normals: np.ndarray):
    """An ``open3d.geometry.PointCloud`` with per-point ``colors (n, 3)`` and ``normals (n, 3)``."""
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(vertices, dtype=np.float64)))
    pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=np.float64))
    pc.colors = o3d.utility.Vector3dVector(np.ascontiguousarray(colors, dtype=np.float64))
    return pc


def set_cloud_colors(geometry, colors: np.ndarray) -> None:
    """Recolour a point cloud in place."""
    import open3d as o3d

    geometry.colors = o3d.utility.Vector3dVector(np.ascontiguousarray(colors, dtype=np.float64))


def splat_surface(vertices: np.ndarray, normals: np.ndarray,
                  radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(V, F, owner)``: a hexagon of ``radius`` about each point in its tangent plane; ``owner[f]``
    is the point of triangle ``f``."""
    P = np.asarray(vertices, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    n = len(P)
    # a tangent frame per point: any vector not parallel to the normal, made orthogonal
    helper = np.where(np.abs(N[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(N, helper)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(N, t1)
    ang = 2 * np.pi * np.arange(SPLAT_SIDES) / SPLAT_SIDES
    ring = (np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None]) * radius
    V = np.concatenate([P[:, None], P[:, None] + ring], axis=1).reshape(-1, 3)  # centre, then corners
    base = (np.arange(n) * (SPLAT_SIDES + 1))[:, None]
    k = np.arange(SPLAT_SIDES)[None, :]
    F = np.stack([np.broadcast_to(base, (n, SPLAT_SIDES)), base + 1 + k, base + 1 + (k + 1) % SPLAT_SIDES], axis=-1)
    return V, F.reshape(-1, 3), np.repeat(np.arange(n), SPLAT_SIDES)


class PointPicker(Picker):
    """:class:`~corrkit_app.picking.Picker` for a point cloud, casting rays at its splat surface."""

    def __init__(self, vertices: np.ndarray, normals: np.ndarray, spacing: float | None = None):
        P = np.asarray(vertices, dtype=np.float64)
        if spacing is None:
            from corrkit.pointcloud import mean_spacing

            spacing = mean_spacing(P) if len(P) > 6 else 1.0
        self.spacing = float(spacing)
        V, F, self.owner = splat_surface(P, normals, SPLAT_RADIUS * self.spacing)
        super().__init__(V, F)
        self.points = P
        self.faces = None  # no triangles of its own: callers test ``faces is None`` for a cloud
        self._splat_faces = F
        self._tree = None  # a k-d tree of the points, made on the first pick

    def _ensure(self):
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                o3d.core.Tensor(self._splat_faces.astype(np.uint32)))
            self._scene = scene
        return self._scene

    def pick(self, origin: np.ndarray, direction: np.ndarray) -> int | None:
        """The point nearest to where the ray first hits the splat surface, or None.

        Not the hit splat's own point: overlapping splats of a tilted surface put a neighbour's
        splat in front of a point, so the hit position decides.
        """
        origin = np.asarray(origin, dtype=np.float64)
        direction = np.asarray(direction, dtype=np.float64)
        t, tri = self.cast(origin[None], direction[None])
        if tri[0] < 0:
            return None
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(self.points)
        return int(self._tree.query(origin + t[0] * direction)[1])

    def visible(self, eye: np.ndarray, points: np.ndarray, tolerance: float) -> np.ndarray:
        """True for each of ``points`` not hidden behind the cloud's front as seen from ``eye``.

        The tolerance is at least two spacings: a point's neighbours' splats, tilted by the
        surface's curvature, may cross the ray just in front of it.
        """
        return super().visible(eye, points, max(float(tolerance), 2.0 * self.spacing))
