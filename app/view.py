"""A QWidget showing one shape rendered offscreen by Open3D, with its own orbit camera.

The mouse controls are declared once in :data:`.view_mouse.MOUSE_CONTROLS` (the Help menu lists them).
The frame is rendered at the widget's own size in device pixels (its size times the device pixel
ratio), so the shape fills the pane: the view takes a pooled renderer close to that size
(:func:`corrkit_app.renderer.acquire`, which crops the image from the middle of a Visualizer's
frame) and changes renderer a moment after the pane was resized (until then the last renderer's
image is cropped or scaled to the new size). The camera's image size and principal point follow
the renderer's crop, so projection, picking and labels agree with the pixels exactly. Redraws
are coalesced: any number of camera changes between two event-loop passes cost one frame, and
frames are spaced at least :attr:`MeshView.min_frame_ms` apart. The labels and the title drawn over
the image are :mod:`.view_overlay`'s.
"""

from __future__ import annotations

import time

import numpy as np
from PySide6.QtCore import QElapsedTimer, QPointF, QRectF, Qt, QTimer, Signal
from PySide6.QtGui import QColor, QImage, QPainter
from PySide6.QtWidgets import QSizePolicy, QToolButton, QWidget

from . import renderer as _renderer
from .camera import OrbitCamera
from .picking import Picker
from .view_mouse import MouseNavigation
from .view_overlay import draw_labels, draw_title, title_margin, unhidden_markers


class MeshView(MouseNavigation, QWidget):
    """One 3D view. Emits ``picked(vertex)`` (cleaned index) and ``cameraChanged()`` on user moves
    (the mouse: :class:`~.view_mouse.MouseNavigation`)."""

    picked = Signal(int)
    pickMissed = Signal()
    cameraChanged = Signal()

    min_frame_ms = 15
    #: After a resize, the view waits this long without further resizes before changing renderer.
    settle_ms = 150

    def __init__(self, title: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = title
        self.renderer: _renderer.Renderer | None = None  # taken from the pool for the widget's size
        self.camera = OrbitCamera()
        #: ``(before, after)`` relative camera states while a mouse move's ``cameraChanged`` is emitted, else None.
        self.last_motion: tuple[dict, dict] | None = None
        self.picker: Picker | None = None
        self.vertices: np.ndarray | None = None
        self._faces: np.ndarray | None = None
        self._normals: np.ndarray | None = None
        self._image: QImage | None = None
        self._colors: np.ndarray | None = None
        self._pixels: np.ndarray | None = None
        self._dirty = False
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self._on_timer)
        self._settle_timer = QTimer(self)
        self._settle_timer.setSingleShot(True)
        self._settle_timer.timeout.connect(self.fit_renderer)
        self._since_frame = QElapsedTimer()
        self._init_mouse()
        self._labels: list[tuple[int, str, np.ndarray]] = []
        self._pending_markers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # for the next frame
        self._visible_labels: list[tuple[QPointF, str, np.ndarray]] = []
        self._marker_base = 0.01  # the marker spheres' radius at the fitted point size
        self._fitted_point_size: float | None = None  # a cloud's point size when it was framed
        self._last_markers: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # as last applied
        self.placeholder = "No shape loaded.\nFile > Open pair, or drop two mesh files here."
        self.info = ""
        self.frame_times: list[float] = []
        self.setMinimumSize(200, 160)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setMouseTracking(False)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self._released = False
        self.reset_button = QToolButton(self)
        self.reset_button.setText("Reset")
        self.reset_button.setToolTip("Back to the home camera (R resets both views)")
        self.reset_button.setAutoRaise(True)
        self.reset_button.clicked.connect(self.reset_camera)

    def resizeEvent(self, event) -> None:  # noqa: N802 - Qt override
        b = self.reset_button
        b.adjustSize()
        b.move(self.width() - b.width() - 6, 26)
        super().resizeEvent(event)
        if self.renderer is not None and not self._released:
            self._update_image_size()
            self._settle_timer.start(self.settle_ms)

    # --- size ----------------------------------------------------------------------------------
    def device_size(self) -> tuple[int, int]:
        """The widget's size in device pixels (its size times the device pixel ratio)."""
        dpr = self.devicePixelRatioF()
        return max(int(round(self.width() * dpr)), 1), max(int(round(self.height() * dpr)), 1)

    def fit_renderer(self) -> None:
        """Use a renderer that gives this widget's size without scaling (a pooled one; the scene moves along)."""
        self._settle_timer.stop()
        if self._released:
            return
        need = self.device_size()
        old = self.renderer
        if old is None or not old.fits(*need):
            new = _renderer.acquire(*need)
            if old is not None:
                new.load_scene(old.scene)
                _renderer.release(old)
            self.renderer = new
        self._update_image_size()

    def _update_top_margin(self, image_height: int) -> None:
        # the home view keeps the shape below the title lines (in image pixels)
        rows = title_margin(self.font(), self.title, self.info, self.width())
        self.camera.top_margin = rows * image_height / max(self.height(), 1)

    @property
    def resizing(self) -> bool:
        """True between a resize and the renderer change that follows it."""
        return self._settle_timer.isActive()

    def _update_image_size(self) -> None:
        w, h = self.renderer.image_size(*self.device_size())
        self._update_top_margin(h)
        self.camera.set_image(w, h, *self.renderer.principal_point(w, h))
        self._update_label_positions()
        self.request_render()

    # --- content ----------------------------------------------------------------------------------
    def set_shape(self, vertices: np.ndarray, faces: np.ndarray | None, colors: np.ndarray,
                  normals: np.ndarray | None = None) -> None:
        """Show a new mesh and frame it; ``faces`` None shows a point cloud (with ``normals`` when
        given, else estimated; :mod:`corrkit_app.point_render`)."""
        self.fit_renderer()
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self._normals = None
        self._faces = None if faces is None else np.asarray(faces, dtype=np.int64)
        self.renderer.set_mesh(self.vertices, faces, colors, normals)
        self._colors = np.asarray(colors).copy()
        if faces is None:
            from .point_render import PointPicker

            self._normals = self.renderer.scene.normals
            self.picker = PointPicker(self.vertices, self._normals)
        else:
            self.picker = Picker(self.vertices, faces)
        self._update_top_margin(self.camera.height)
        self.camera.fit(self.vertices)
        self._marker_base = 0.012 * self.camera.radius * 2
        self._fitted_point_size = None
        if faces is None:  # points about as wide as their spacing on screen, so the back shows through less
            from .point_render import fitted_point_size

            self.renderer.set_point_size(fitted_point_size(self.camera, self.vertices, self.picker.spacing))
            self._fitted_point_size = self.renderer.scene.point_size
        self._labels = []
        self._pending_markers = self._last_markers = None  # they belonged to the shape before
        self.request_render()

    def clear_shape(self) -> None:
        """Show nothing."""
        if self.renderer is not None:
            self.renderer.clear()
        self.vertices, self.picker, self._image = None, None, None
        self._colors = None
        self._labels = []
        self._pending_markers = self._last_markers = None
        self.update()

    def set_colors(self, colors: np.ndarray) -> None:
        """Recolour the mesh (no-op when the colours are unchanged: a GPU upload costs ~30 ms at 5k)."""
        if self.vertices is not None:
            colors = np.asarray(colors)
            last = self._colors
            if last is not None and last.shape == colors.shape and (last is colors or np.array_equal(last, colors)):
                return
            self._colors = colors.copy()
            self.renderer.set_colors(colors)
            self.request_render()

    def set_markers(self, vertices: np.ndarray, colors: np.ndarray, scales: np.ndarray) -> None:
        """Spheres at cleaned vertices ``vertices (l,)`` with ``colors (l, 3)`` and radius factors.

        They go to the renderer with the next frame: one landmark edit sets the markers two or
        three times (the landmarks, the selection, the pending pair), and the click that makes it
        should start the re-match without waiting for geometry it would replace at once.
        """
        if self.vertices is None:
            return
        self._pending_markers = (np.asarray(vertices, dtype=np.int64), np.asarray(colors),
                                 np.asarray(scales, dtype=np.float64))
        self.request_render()

    def _apply_markers(self) -> None:
        if self._pending_markers is not None and self.renderer is not None and self.vertices is not None:
            vertices, colors, scales = self._last_markers = self._pending_markers
            self.renderer.set_markers(self.vertices[vertices], colors, self.marker_radius * scales)
        self._pending_markers = None

    @property
    def marker_radius(self) -> float:
        """The landmark spheres' radius (world units): a fixed share of the shape's size, grown with a
        cloud's points beyond their fitted size so that larger points do not bury the spheres."""
        fitted = self._fitted_point_size
        if fitted is None or not self.is_point_cloud:
            return self._marker_base
        return self._marker_base * max(1.0, self.point_size / fitted)

    def set_labels(self, labels: list[tuple[int, str, np.ndarray]]) -> None:
        """Text labels ``(vertex, text, rgb)`` drawn beside visible vertices."""
        self._labels = list(labels)
        if not self._dirty:  # else the coming frame places them (ray casting them now would be in vain)
            self._update_label_positions()
        self.update()

    def set_wireframe(self, on: bool) -> None:
        """Show triangle edges."""
        if self.renderer is None:
            self.fit_renderer()
        self.renderer.set_wireframe(on)
        self.request_render()

    @property
    def is_point_cloud(self) -> bool:
        """True when the view shows a point cloud (a shape without faces)."""
        return self.vertices is not None and self._faces is None

    @property
    def point_size(self) -> float:
        """Point size of a point cloud, in pixels."""
        if self.renderer is None:
            from .point_render import DEFAULT_POINT_SIZE

            return DEFAULT_POINT_SIZE
        return self.renderer.scene.point_size

    def set_point_size(self, pixels: float) -> None:
        """Draw a point cloud's points ``pixels`` wide (kept within the allowed range)."""
        if self.renderer is None:
            self.fit_renderer()
        self.renderer.set_point_size(pixels)
        if self._pending_markers is None and self._last_markers is not None:
            self._pending_markers = self._last_markers  # the spheres follow the points' size
        self._update_label_positions()
        self.request_render()

    def set_lit(self, on: bool) -> None:
        """Shaded or flat colours."""
        if self.renderer is None:
            self.fit_renderer()
        self.renderer.set_lit(on)
        self.request_render()

    def vertex_normal(self, v: int) -> np.ndarray:
        """The unit normal at cleaned vertex ``v`` (area-weighted over its faces; a point cloud's own)."""
        if self._normals is None:
            from corrkit.geometry import vertex_normals

            self._normals = vertex_normals(self.vertices, self._faces)
        return self._normals[int(v)]

    def frame_vertex(self, v: int, extent: float, fill: float = 0.45) -> None:
        """Turn and zoom to look straight at cleaned vertex ``v`` with a neighbourhood of ``extent`` around it."""
        if self.vertices is None:
            return
        self.camera.frame_point(self.vertices[int(v)], self.vertex_normal(v), extent, fill=fill)
        self.request_render()
        self.cameraChanged.emit()

    def frame_region(self, v: int, extent: float) -> None:
        """Show the region of radius ``extent`` about cleaned vertex ``v`` with its surroundings.

        The view looks along ``v``'s normal at the centroid of the surface within ``1.5 extent``,
        not at ``v`` itself, so a vertex on a border or a tip comes with the shape around it instead
        of half an empty image; the region spans about a third of the image.
        """
        if self.vertices is None:
            return
        from .camera import framing_directions

        V, cam = self.vertices, self.camera
        centre = V[np.linalg.norm(V - V[int(v)], axis=1) <= 1.5 * extent].mean(axis=0)
        # along the normal unless another part of the shape hides v from there (an arm over the flank)
        for n in [*framing_directions(self.vertex_normal(v), -cam.home_R[1]), self.vertex_normal(v)]:
            cam.frame_point(centre, n, extent, fill=0.3)
            if self.picker is None or self.picker.visible(cam.eye, V[int(v)], 1e-3 * cam.radius)[0]:
                break
        self.request_render()
        self.cameraChanged.emit()

    def set_home_rotation(self, R: np.ndarray) -> None:
        """The home orientation (and go there)."""
        self.camera.set_home_rotation(R)
        self.request_render()

    def reset_camera(self) -> None:
        """Home view."""
        self.camera.reset()
        self.request_render()
        self.cameraChanged.emit()

    # --- rendering -------------------------------------------------------------------------------
    def request_render(self) -> None:
        """Ask for a frame; many requests before the next event-loop pass give one frame."""
        self._dirty = True
        if not self._timer.isActive():
            wait = 0
            if self._since_frame.isValid():
                wait = max(0, self.min_frame_ms - int(self._since_frame.elapsed()))
            self._timer.start(wait)

    def _on_timer(self) -> None:
        if self._dirty:
            self.render_now()

    def render_now(self) -> None:
        """Render immediately and repaint."""
        self._dirty = False
        if self._released or self.vertices is None or self.renderer is None:
            self.update()
            return
        self._apply_markers()
        t0 = time.perf_counter()
        pix = self.renderer.render(self.camera)
        self._pixels = pix
        h, w, _ = pix.shape
        self._image = QImage(pix.data, w, h, 3 * w, QImage.Format.Format_RGB888)
        self.frame_times.append(time.perf_counter() - t0)
        del self.frame_times[:-100]
        self._since_frame.start()
        self._update_label_positions()
        self.update()

    @property
    def frame(self) -> np.ndarray | None:
        """The last rendered frame, ``(height, width, 3)`` uint8 RGB (None before the first)."""
        return self._pixels

    @property
    def colors(self) -> np.ndarray | None:
        """The vertex colours shown, ``(n, 3)`` in [0, 1] (None without a shape)."""
        return self._colors

    @property
    def pending(self) -> bool:
        """True while a requested frame has not been rendered yet."""
        return self._dirty

    def image_rect(self) -> QRectF:
        """Where the rendered image is drawn in widget coordinates: the whole widget."""
        return QRectF(0, 0, self.width(), self.height())

    def _scale(self) -> tuple[float, float]:
        # image pixels per widget unit (the device pixel ratio, or less while a renderer is too small)
        return self.camera.width / max(self.width(), 1), self.camera.height / max(self.height(), 1)

    def widget_to_image(self, pos: QPointF) -> tuple[float, float] | None:
        """Image-pixel coordinates of a widget point, or None outside the image."""
        if not self.image_rect().contains(pos):
            return None
        sx, sy = self._scale()
        return pos.x() * sx, pos.y() * sy

    def image_to_widget(self, px: float, py: float) -> QPointF:
        """Widget coordinates of an image pixel."""
        sx, sy = self._scale()
        return QPointF(px / sx, py / sy)

    def image_contains(self, px: np.ndarray) -> np.ndarray:
        """True for each image position ``px (l, 2)`` inside the image."""
        px = np.asarray(px, dtype=np.float64).reshape(-1, 2)
        return (px[:, 0] >= 0) & (px[:, 0] < self.camera.width) & (px[:, 1] >= 0) & (px[:, 1] < self.camera.height)

    def vertex_widget_pos(self, v: int) -> QPointF:
        """Widget position where cleaned vertex ``v`` appears (for tests and overlays)."""
        px, _ = self.camera.project(self.vertices[int(v)][None])
        return self.image_to_widget(float(px[0, 0]), float(px[0, 1]))

    def visible_vertices(self) -> np.ndarray:
        """Cleaned vertices facing the camera and not hidden (by ray casting), inside the image."""
        if self.vertices is None:
            return np.zeros(0, np.int64)
        px, z = self.camera.project(self.vertices)
        idx = np.flatnonzero((z > 0) & self.image_contains(px))
        vis = self.picker.visible(self.camera.eye, self.vertices[idx], 1e-3 * self.camera.radius)
        return idx[vis]

    def _update_label_positions(self) -> None:
        self._visible_labels = []
        if not self._labels or self.vertices is None or self.picker is None:
            return
        verts = np.array([v for v, _, _ in self._labels], dtype=np.int64)
        pts = self.vertices[verts]
        vis = unhidden_markers(self.camera, self.picker, pts, self.marker_radius)
        px, z = self.camera.project(pts)
        inside = self.image_contains(px)  # a label whose marker is outside the image is hidden
        for k, (_, text, rgb) in enumerate(self._labels):
            if vis[k] and inside[k] and z[k] > 0:
                self._visible_labels.append((self.image_to_widget(*px[k]), text, rgb))

    def paintEvent(self, event) -> None:  # noqa: N802 - Qt override
        p = QPainter(self)
        bg = QColor.fromRgbF(*_renderer.BACKGROUND)
        p.fillRect(self.rect(), bg)
        if self._image is not None and self.vertices is not None:
            p.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, True)
            p.drawImage(self.image_rect(), self._image)
            draw_labels(p, self._visible_labels, self.width())
        else:
            p.setPen(QColor(110, 110, 110))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, self.placeholder)
        draw_title(p, self.title, self.info, self.width(), self.reset_button.x())
        p.end()

    # --- life ------------------------------------------------------------------------------------
    def release(self) -> None:
        """Give the Visualizer back to the pool; the view shows nothing afterwards."""
        if not self._released:
            self._timer.stop()
            self._settle_timer.stop()
            if self.renderer is not None:
                _renderer.release(self.renderer)
            self.renderer = None
            self._released = True
            self.vertices, self.picker = None, None
