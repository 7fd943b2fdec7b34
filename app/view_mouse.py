"""What the mouse does in a 3D view: orbit, pan, zoom and picking (mixed into :class:`~.view.MeshView`).

The gestures are declared once in :data:`MOUSE_CONTROLS` (Help > Controls lists them). A press that
moves at most :data:`CLICK_SLOP` pixels before its release is a click, which picks the vertex under
it; a larger move drags the camera. Each user move emits ``cameraChanged`` with
:attr:`~.view.MeshView.last_motion` set, so a linked view can follow.
"""

from __future__ import annotations

from PySide6.QtCore import QPointF, Qt

CLICK_SLOP = 4  # pixels a press may move and still count as a click

#: What the mouse does in a view, as ``(gesture, effect)`` (listed by Help > Controls).
MOUSE_CONTROLS = (
    ("Left drag", "orbit (turn the shape)"),
    ("Right or middle drag, Shift + left drag", "pan"),
    ("Wheel", "zoom"),
    ("Click", "pick a vertex: show its match; in landmark mode, place a landmark"),
    ("Click on a landmark marker", "select that landmark"),
    ("Click beside the shape", "clear the picked point"),
)


class MouseNavigation:
    """The mouse events of a :class:`~.view.MeshView` (which owns the camera, the picker, the signals
    ``picked``, ``pickMissed`` and ``cameraChanged``, and calls :meth:`_init_mouse` when built)."""

    def _init_mouse(self) -> None:
        self._press_pos: QPointF | None = None
        self._last_pos: QPointF | None = None
        self._drag_button = Qt.MouseButton.NoButton
        self._moved = False

    def mousePressEvent(self, event) -> None:  # noqa: N802
        self._press_pos = event.position()
        self._last_pos = event.position()
        self._drag_button = event.button()
        if event.button() == Qt.MouseButton.LeftButton and event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            self._drag_button = Qt.MouseButton.MiddleButton
        self._moved = False
        event.accept()

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._last_pos is None or self.vertices is None:
            return
        pos = event.position()
        if (pos - self._press_pos).manhattanLength() > CLICK_SLOP:
            self._moved = True
        if not self._moved:
            return
        sx, sy = self._scale()
        dx, dy = (pos.x() - self._last_pos.x()) * sx, (pos.y() - self._last_pos.y()) * sy
        self._last_pos = pos
        before = self.camera.relative_state()
        if self._drag_button == Qt.MouseButton.LeftButton:
            self.camera.orbit(dx, dy)
        else:
            self.camera.pan(dx, dy)
        self.request_render()
        self._emit_motion(before)
        event.accept()

    def _emit_motion(self, before: dict) -> None:
        """Emit ``cameraChanged`` for a user move, with :attr:`last_motion` telling a linked view what it was."""
        self.last_motion = (before, self.camera.relative_state())
        try:
            self.cameraChanged.emit()
        finally:
            self.last_motion = None

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        was_click = not self._moved and self._press_pos is not None and self._drag_button == Qt.MouseButton.LeftButton
        self._press_pos = self._last_pos = None
        if was_click:
            self.pick_at(event.position())
        event.accept()

    def wheelEvent(self, event) -> None:  # noqa: N802
        if self.vertices is None:
            return
        steps = event.angleDelta().y() / 120.0
        if steps:
            before = self.camera.relative_state()
            self.camera.zoom(steps)
            self.request_render()
            self._emit_motion(before)
        event.accept()

    def pick_at(self, pos: QPointF) -> int | None:
        """Pick the vertex under a widget position; emits ``picked`` or ``pickMissed``."""
        if self.picker is None:
            return None
        img = self.widget_to_image(pos)
        if img is None:
            self.pickMissed.emit()
            return None
        v = self.pick_pixel(*img)
        if v is None:
            self.pickMissed.emit()
        else:
            self.picked.emit(v)
        return v

    def pick_pixel(self, px: float, py: float) -> int | None:
        """Cleaned vertex under render pixel ``(px, py)`` (nearest corner of the hit triangle)."""
        if self.picker is None:
            return None
        o, d = self.camera.ray(px, py)
        return self.picker.pick(o, d)
