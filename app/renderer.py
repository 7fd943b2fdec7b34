"""Offscreen Open3D rendering of one mesh plus markers, and the process-wide Visualizer pool.

The legacy ``open3d.visualization.Visualizer`` is created with ``visible=False`` (EGL without a
display, GLX under X) and read back with ``capture_screen_float_buffer``. Two facts shape this
module (see ``../shared/notes/open3d-in-qt.md``):

- it cannot be resized, so it renders at a fixed size and the Qt widget scales the image;
- under EGL, destroying any Visualizer blanks the others, so Visualizers are never destroyed:
  :func:`acquire` hands out a pooled :class:`Renderer` and :func:`release` gives it back, cleared.

Everything here must run on the GUI thread.
"""

from __future__ import annotations

import numpy as np

DEFAULT_SIZE = (800, 600)
BACKGROUND = (1.0, 1.0, 1.0)

_pool: list[Renderer] = []
_in_use: set[int] = set()


class Renderer:
    """One offscreen Visualizer showing a single triangle mesh and a set of sphere markers."""

    def __init__(self, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]):
        import open3d as o3d

        self._o3d = o3d
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        self.width, self.height = int(width), int(height)
        self.vis = o3d.visualization.Visualizer()
        if not self.vis.create_window(window_name="corrkit", width=self.width, height=self.height, visible=False):
            raise RuntimeError(
                "Open3D could not create an offscreen OpenGL context; install the EGL/Mesa "
                "system packages (libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri) or run under Xvfb"
            )
        opt = self.vis.get_render_option()
        opt.background_color = np.array(BACKGROUND)
        opt.mesh_show_back_face = True
        opt.light_on = True
        self.mesh = None
        self.markers = None
        self._sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=10)
        self._sphere_v = np.asarray(self._sphere.vertices).copy()
        self._sphere_f = np.asarray(self._sphere.triangles).copy()
        self._sphere_n = self._sphere_v.copy()

    # --- scene ---------------------------------------------------------------------------------
    def clear(self) -> None:
        """Remove every geometry."""
        self.vis.clear_geometries()
        self.mesh = None
        self.markers = None

    def set_mesh(self, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> None:
        """Show a new mesh (replacing everything) with per-vertex ``colors (n, 3)`` in [0, 1]."""
        o3d = self._o3d
        self.clear()
        m = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.ascontiguousarray(vertices, dtype=np.float64)),
            o3d.utility.Vector3iVector(np.ascontiguousarray(faces, dtype=np.int32)),
        )
        m.compute_vertex_normals()
        m.vertex_colors = o3d.utility.Vector3dVector(np.ascontiguousarray(colors, dtype=np.float64))
        # Back faces are only ever seen through holes; skipping them on closed meshes saves about
        # a third of the frame time at 50k vertices.
        from corrkit.geometry import boundary_vertices

        self.vis.get_render_option().mesh_show_back_face = len(boundary_vertices(faces)) > 0
        self.vis.add_geometry(m, reset_bounding_box=True)
        self.mesh = m

    def set_colors(self, colors: np.ndarray) -> None:
        """Recolour the mesh in place."""
        if self.mesh is None:
            return
        self.mesh.vertex_colors = self._o3d.utility.Vector3dVector(np.ascontiguousarray(colors, dtype=np.float64))
        self.vis.update_geometry(self.mesh)

    def set_markers(self, positions: np.ndarray, colors: np.ndarray, radii: np.ndarray) -> None:
        """Replace the markers by spheres at ``positions (l, 3)`` with ``colors (l, 3)``, ``radii (l,)``."""
        o3d = self._o3d
        if self.markers is not None:
            self.vis.remove_geometry(self.markers, reset_bounding_box=False)
            self.markers = None
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        if len(positions) == 0 or self.mesh is None:
            return
        colors = np.asarray(colors, dtype=np.float64).reshape(-1, 3)
        radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(positions),)).copy()
        nv = len(self._sphere_v)
        V = (self._sphere_v[None] * radii[:, None, None] + positions[:, None]).reshape(-1, 3)
        F = (self._sphere_f[None] + nv * np.arange(len(positions))[:, None, None]).reshape(-1, 3)
        N = np.tile(self._sphere_n, (len(positions), 1))
        C = np.repeat(colors, nv, axis=0)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32)))
        m.vertex_normals = o3d.utility.Vector3dVector(np.ascontiguousarray(N))
        m.vertex_colors = o3d.utility.Vector3dVector(C)
        self.vis.add_geometry(m, reset_bounding_box=False)
        self.markers = m

    def set_wireframe(self, on: bool) -> None:
        """Overlay the triangle edges."""
        self.vis.get_render_option().mesh_show_wireframe = bool(on)

    def set_lit(self, on: bool) -> None:
        """Shaded (True) or exact flat vertex colours (False)."""
        self.vis.get_render_option().light_on = bool(on)

    # --- frames --------------------------------------------------------------------------------
    def render(self, camera) -> np.ndarray:
        """Render through ``camera`` (an :class:`~corrkit_app.camera.OrbitCamera` of this size).

        Returns an ``(height, width, 3)`` uint8 RGB image, rows from top to bottom.
        """
        o3d = self._o3d
        params = o3d.camera.PinholeCameraParameters()
        K = camera.intrinsic_matrix()
        params.intrinsic = o3d.camera.PinholeCameraIntrinsic(
            self.width, self.height, K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        )
        params.extrinsic = camera.extrinsic()
        self.vis.get_view_control().convert_from_pinhole_camera_parameters(params, allow_arbitrary=True)
        buf = np.asarray(self.vis.capture_screen_float_buffer(do_render=True))
        return np.ascontiguousarray((np.clip(buf, 0, 1) * 255 + 0.5).astype(np.uint8))


def acquire(width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]) -> Renderer:
    """A free pooled :class:`Renderer` of this size, creating one if none is free."""
    for r in _pool:
        if id(r) not in _in_use and (r.width, r.height) == (width, height):
            _in_use.add(id(r))
            return r
    r = Renderer(width, height)
    _pool.append(r)
    _in_use.add(id(r))
    return r


def release(renderer: Renderer) -> None:
    """Give a renderer back to the pool (cleared, never destroyed)."""
    if id(renderer) in _in_use:
        renderer.clear()
        renderer.set_wireframe(False)
        renderer.set_lit(True)
        _in_use.discard(id(renderer))


def pool_size() -> int:
    """Number of Visualizers created in this process (for tests and diagnostics)."""
    return len(_pool)
