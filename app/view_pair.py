"""The window's two 3D views as a pair: their panels and splitter, linked cameras, display options.

:class:`ViewPair` owns what acts on both views at once and nothing of the window's: turning one
view turns the other while the cameras are linked, Reset, Wireframe, Shaded and the point size
apply to both, and :meth:`ViewPair.render_all` renders both at their own size (screenshots). The
View menu's actions call these methods (handler owner ``"views"`` in :mod:`.actions`); the
window passes whether the cameras are linked and what to do after a change (schedule the
autosave, which stores the cameras and display options).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QSplitter, QVBoxLayout, QWidget

from .interaction import SOURCE, TARGET
from .view import MeshView


class ViewPanel(QWidget):
    """A frame around one view (a place for per-view controls)."""

    def __init__(self, title: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.view = MeshView(title, self)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.view, 1)


class ViewPair:
    """The source and target views side by side in one splitter.

    ``linked()`` tells whether the cameras are linked now (the View menu's toggle); ``changed()``
    is called after every camera or display change the pair makes.
    """

    def __init__(self, linked: Callable[[], bool], changed: Callable[[], None]):
        self.panels = [ViewPanel("Source"), ViewPanel("Target")]
        self.views = [p.view for p in self.panels]
        self.splitter = QSplitter(Qt.Orientation.Horizontal)
        for p in self.panels:
            self.splitter.addWidget(p)
        self._linked, self._changed = linked, changed
        self._syncing = False  # the other view's camera is being set: its change is not echoed back
        for side, view in enumerate(self.views):
            view.cameraChanged.connect(functools.partial(self._on_camera_changed, side))

    def _on_camera_changed(self, side: int) -> None:
        if self._syncing:
            return
        if self._linked():
            other = self.views[1 - side]
            if other.vertices is not None:
                self._syncing = True
                try:
                    motion = self.views[side].last_motion
                    if motion is None:  # switching the link on, a reset, a framed point: copy the state
                        other.camera.set_relative_state(self.views[side].camera.relative_state())
                    else:  # a drag or wheel step: the same motion, each view keeps its own framing
                        other.camera.follow_motion(*motion)
                    other.request_render()
                finally:
                    self._syncing = False
        self._changed()

    def set_linked(self, on: bool) -> None:
        """Link the cameras (the target follows the source now, and each follows the other later)."""
        if on and self.views[SOURCE].vertices is not None and self.views[TARGET].vertices is not None:
            self._on_camera_changed(SOURCE)
        self._changed()

    def frame_regions(self, target_vertex: int, target_extent: float, source_vertex: int | None,
                      source_extent: float) -> None:
        """Frame a target region and its counterpart on the source, each in its own view.

        Linked cameras would give the source the target's turn, which in another pose shows some
        other part of the shape; with ``source_vertex`` None (no counterpart) the source follows
        as linked.
        """
        self._syncing = True
        try:
            self.views[TARGET].frame_region(target_vertex, target_extent)
            if source_vertex is not None and self.views[SOURCE].vertices is not None:
                self.views[SOURCE].frame_region(source_vertex, source_extent)
        finally:
            self._syncing = False
        if source_vertex is None:
            self._on_camera_changed(TARGET)
        else:
            self._changed()

    def reset(self) -> None:
        """Reset both cameras."""
        for v in self.views:
            v.camera.reset()
            v.request_render()
        self._changed()

    def set_wireframe(self, on: bool) -> None:
        """Show triangle edges in both views."""
        for v in self.views:
            v.set_wireframe(on)
        self._changed()

    def set_lit(self, on: bool) -> None:
        """Shaded (lit) or flat colours."""
        for v in self.views:
            v.set_lit(on)
        self._changed()

    def scale_points(self, factor: float) -> None:
        """Point clouds' points ``factor`` times larger in both views (View > Larger/Smaller points)."""
        for v in self.views:
            v.set_point_size(v.point_size * float(factor))

    def render_all(self) -> None:
        """Render both views now at their own size (instead of waiting for the resize and frame timers)."""
        for v in self.views:
            v.fit_renderer()
            v.render_now()

    def grab(self, widget: QWidget):
        """A QPixmap of ``widget`` (containing the views) as shown, both rendered now, without the reset buttons."""
        self.render_all()
        for v in self.views:
            v.reset_button.hide()
        try:
            return widget.grab()
        finally:
            for v in self.views:
                v.reset_button.show()
