"""Offscreen Open3D rendering of one mesh plus markers, and the process-wide Visualizer pool.

The legacy ``open3d.visualization.Visualizer`` is created with ``visible=False`` (EGL without a
display, GLX under X) and read back with ``capture_screen_float_buffer``. Three facts shape this
module (see ``../shared/notes/open3d-in-qt.md``):

- a Visualizer cannot be resized, and it always puts the principal point at the centre of its
  window (``allow_arbitrary`` honours the focal length only). A view of ``w x h`` pixels is
  therefore rendered by a Visualizer at least that large, with the view's focal length, and
  **cropped from the middle** of its frame (:meth:`Renderer.crop_box`); the principal point of
  the crop is :meth:`Renderer.principal_point`, which the view's camera uses for projecting and
  picking, so both agree with the pixels exactly;
- the read-back costs in proportion to the Visualizer's whole window (measured: a 1920x1200
  window costs about 4-5 times an 800x600 one, whatever is cropped), so one Visualizer at the
  screen size would make small panes slow. :func:`acquire` hands out a pooled Visualizer close
  to the size asked for (sizes rounded up to :data:`SIZE_STEP`), and a view changes Visualizer
  when its pane was resized (:meth:`Renderer.load_scene` replays what it showed);
- under EGL, destroying any Visualizer blanks the others, so Visualizers are never destroyed:
  :func:`release` gives one back to the pool, cleared. The pool stops growing at
  :data:`POOL_LIMIT`; beyond it the nearest free size is reused (a larger one is cropped, a
  smaller one is scaled up by the view).

Everything here must run on the GUI thread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Size of the first Visualizers (before a view knows its own size).
DEFAULT_SIZE = (800, 600)
BACKGROUND = (1.0, 1.0, 1.0)
#: New Visualizers are this many pixels larger than asked for, rounded up (fewer distinct sizes).
SIZE_STEP = 64
#: A free Visualizer is reused for a smaller request while its area is at most this many times the request's.
AREA_SLACK = 1.6
#: Largest side of a Visualizer (bigger views are drawn scaled up).
MAX_SIDE = 4096
#: Visualizers made before the pool reuses sizes that do not fit well.
POOL_LIMIT = 12

_pool: list[Renderer] = []
_in_use: set[int] = set()


@dataclass
class Scene:
    """What a renderer shows, kept so that another renderer can show the same (:meth:`Renderer.load_scene`)."""

    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    colors: np.ndarray | None = None
    markers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # positions, colours, radii
    wireframe: bool = False
    lit: bool = True
    normals: np.ndarray | None = None  # a point cloud's (faces None)
    point_size: float = 4.0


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
        self.scene = Scene()
        self._sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=10)
        self._sphere_v = np.asarray(self._sphere.vertices).copy()
        self._sphere_f = np.asarray(self._sphere.triangles).copy()
        self._sphere_n = self._sphere_v.copy()

    # --- sizes ---------------------------------------------------------------------------------
    def image_size(self, width: int, height: int) -> tuple[int, int]:
        """The largest image of ``width x height``'s aspect this renderer can give (the request when it fits)."""
        width, height = max(int(width), 1), max(int(height), 1)
        if width <= self.width and height <= self.height:
            return width, height
        s = min(self.width / width, self.height / height)
        return max(int(width * s), 1), max(int(height * s), 1)

    def crop_box(self, width: int, height: int) -> tuple[int, int]:
        """Top-left corner ``(x0, y0)`` of a ``width x height`` image cropped from the middle of the frame."""
        return (self.width - int(width)) // 2, (self.height - int(height)) // 2

    def principal_point(self, width: int, height: int) -> tuple[float, float]:
        """Principal point ``(cx, cy)`` of the cropped ``width x height`` image, in its own pixels."""
        x0, y0 = self.crop_box(width, height)
        return (self.width - 1) / 2 - x0, (self.height - 1) / 2 - y0

    def fits(self, width: int, height: int) -> bool:
        """True when a ``width x height`` image is cropped (not scaled) and little is read back in vain."""
        return width <= self.width and height <= self.height and (
            self.width * self.height <= AREA_SLACK * max(width * height, 1) or self.width * self.height
            <= (width + SIZE_STEP) * (height + SIZE_STEP))

    # --- scene ---------------------------------------------------------------------------------
    def clear(self) -> None:
        """Remove every geometry."""
        self.vis.clear_geometries()
        self.mesh = None
        self.markers = None
        self.scene = Scene(wireframe=self.scene.wireframe, lit=self.scene.lit, point_size=self.scene.point_size)

    def load_scene(self, scene: Scene) -> None:
        """Show what ``scene`` describes (the mesh, its colours, the markers and the options)."""
        self.clear()
        self.set_wireframe(scene.wireframe)
        self.set_lit(scene.lit)
        self.set_point_size(scene.point_size)
        if scene.vertices is not None:
            self.set_mesh(scene.vertices, scene.faces, scene.colors, scene.normals)
            if scene.markers is not None:
                self.set_markers(*scene.markers)

    def set_mesh(self, vertices: np.ndarray, faces: np.ndarray | None, colors: np.ndarray,
                 normals: np.ndarray | None = None) -> None:
        """Show a new mesh (replacing everything) with per-vertex ``colors (n, 3)`` in [0, 1].

        ``faces`` None: a point cloud with ``normals`` (:mod:`corrkit_app.point_render`).
        """
        o3d = self._o3d
        self.clear()
        if faces is None:
            from .point_render import cloud_normals, point_cloud_geometry

            normals = cloud_normals(vertices, normals)
            self.mesh = point_cloud_geometry(vertices, colors, normals)
            self.vis.add_geometry(self.mesh, reset_bounding_box=True)
            self.scene.vertices, self.scene.faces, self.scene.colors = vertices, None, colors
            self.scene.normals = normals
            return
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
        self.scene.vertices, self.scene.faces, self.scene.colors = vertices, faces, colors

    def set_colors(self, colors: np.ndarray) -> None:
        """Recolour the mesh in place."""
        if self.mesh is None:
            return
        if self.scene.faces is None:  # a point cloud
            from .point_render import set_cloud_colors

            set_cloud_colors(self.mesh, colors)
        else:
            self.mesh.vertex_colors = self._o3d.utility.Vector3dVector(np.ascontiguousarray(colors, dtype=np.float64))
        self.vis.update_geometry(self.mesh)
        self.scene.colors = colors

    def set_markers(self, positions: np.ndarray, colors: np.ndarray, radii: np.ndarray) -> None:
        """Replace the markers by spheres at ``positions (l, 3)`` with ``colors (l, 3)``, ``radii (l,)``."""
        o3d = self._o3d
        if self.markers is not None:
            self.vis.remove_geometry(self.markers, reset_bounding_box=False)
            self.markers = None
        self.scene.markers = None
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
        self.scene.markers = (positions, colors, radii)

    def set_wireframe(self, on: bool) -> None:
        """Overlay the triangle edges."""
        self.vis.get_render_option().mesh_show_wireframe = bool(on)
        self.scene.wireframe = bool(on)

    def set_point_size(self, pixels: float) -> None:
        """Size of a point cloud's points, in pixels of the Visualizer's frame."""
        from .point_render import clamp_point_size

        self.scene.point_size = clamp_point_size(pixels)
        self.vis.get_render_option().point_size = self.scene.point_size

    def set_lit(self, on: bool) -> None:
        """Shaded (True) or exact flat vertex colours (False)."""
        self.vis.get_render_option().light_on = bool(on)
        self.scene.lit = bool(on)

    # --- frames --------------------------------------------------------------------------------
    def render(self, camera) -> np.ndarray:
        """Render through ``camera`` (an :class:`~corrkit_app.camera.OrbitCamera`) and crop its image.

        The camera's image (``camera.width x camera.height``, at most this renderer's size) is the
        middle of the frame, so its principal point must be :meth:`principal_point`. Returns an
        ``(height, width, 3)`` uint8 RGB image, rows from top to bottom.
        """
        o3d = self._o3d
        w, h = int(camera.width), int(camera.height)
        if w > self.width or h > self.height:
            raise ValueError(f"a {w}x{h} image does not fit this {self.width}x{self.height} renderer")
        params = o3d.camera.PinholeCameraParameters()
        K = camera.intrinsic_matrix()
        cx, cy = (self.width - 1) / 2, (self.height - 1) / 2
        params.intrinsic = o3d.camera.PinholeCameraIntrinsic(self.width, self.height, K[0, 0], K[1, 1], cx, cy)
        params.extrinsic = camera.extrinsic()
        self.vis.get_view_control().convert_from_pinhole_camera_parameters(params, allow_arbitrary=True)
        buf = np.asarray(self.vis.capture_screen_float_buffer(do_render=True))
        x0, y0 = self.crop_box(w, h)
        crop = buf[y0 : y0 + h, x0 : x0 + w]
        return np.ascontiguousarray((np.clip(crop, 0, 1) * 255 + 0.5).astype(np.uint8))


def _rounded(side: int) -> int:
    return int(min(MAX_SIDE, -(-max(int(side), 1) // SIZE_STEP) * SIZE_STEP))


def acquire(width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]) -> Renderer:
    """A pooled :class:`Renderer` for ``width x height`` images (see the module docstring for which one)."""
    free = [r for r in _pool if id(r) not in _in_use]
    good = [r for r in free if r.fits(width, height)]
    if not good and len(_pool) >= POOL_LIMIT:
        good = [r for r in free if r.width >= width and r.height >= height]
        if not good and free:
            good = [max(free, key=lambda r: min(r.width / max(width, 1), r.height / max(height, 1)))]
    if good:
        r = min(good, key=lambda r: r.width * r.height)
    else:
        r = Renderer(_rounded(width), _rounded(height))
        _pool.append(r)
    _in_use.add(id(r))
    return r


def release(renderer: Renderer) -> None:
    """Give a renderer back to the pool (cleared, never destroyed)."""
    if id(renderer) in _in_use:
        renderer.clear()
        renderer.set_wireframe(False)
        renderer.set_lit(True)
        from .point_render import DEFAULT_POINT_SIZE

        renderer.set_point_size(DEFAULT_POINT_SIZE)
        _in_use.discard(id(renderer))


def pool_size() -> int:
    """Number of Visualizers created in this process (for tests and diagnostics)."""
    return len(_pool)
