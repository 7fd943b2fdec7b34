"""The main window: two linked 3D views, the legend, the landmark dock, progress, autosave, screenshots.

The window is a view of an :class:`~corrkit_app.app_model.AppModel`: it draws what the model's
objects announce (colours, markers, legend, title) and turns mouse clicks, keys and menu actions
into calls on them. It is made by :func:`corrkit_app.build.build_app`, which also adds the
workbench (pipeline, plot, export) and the menus from :mod:`.actions`. The two views, their
linked cameras and display options live in :mod:`.view_pair`, file commands in
:mod:`.file_commands`, message boxes in :mod:`.dialogs`, the autosave in :mod:`.window_autosave`
(what it holds: :mod:`.session_state`).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from PySide6.QtCore import QPointF, Qt, Signal
from PySide6.QtWidgets import (
    QDockWidget,
    QMainWindow,
    QVBoxLayout,
    QWidget,
)

from corrkit.errors import CorrkitError

from . import colors as _colors
from .app_model import AppModel
from .banner import Banner, merge_equal_notes
from .camera import home_rotation
from .dialogs import Dialogs, guarded
from .file_commands import FileCommands
from .interaction import SIDE_NAMES, SOURCE, TARGET, landmark_at
from .landmark_panel import LandmarkPanel
from .legend import LegendWidget
from .status_bar import StatusBar
from .view_pair import ViewPair
from .window_autosave import Autosaver

#: Keys the window handles outside the action table, as ``(what, key, tip)`` (listed by Help > Controls).
KEY_CONTROLS = (
    ("Cancel", "Esc", "Cancel a half-made landmark pair, a move, a suggestion or the picked point"),
)


class MainWindow(QMainWindow):
    """The corrkit desktop app window (made by :func:`corrkit_app.build.build_app`).

    ``interactive=False`` (screenshots, scripted use) sends messages to stderr instead of dialogs.
    """

    loaded = Signal()
    eigenReady = Signal()

    def __init__(self, app: AppModel, interactive: bool = True, autosave: bool = True):
        super().__init__()
        self.app = app
        self.model = app.session
        self.interaction = app.interaction
        self.colouring = app.colouring
        self.loader = app.loader
        self.dialogs = Dialogs(self, interactive)
        self.actions = None  # the ActionSet, attached by build_app
        self.workbench = None  # the Workbench, attached by build_app
        self.help = None  # the Help menu's commands, attached by build_app
        self.correction_ui = None  # Suggest landmark and re-matching, attached by build_app
        self._syncing = False
        self._restored: str | None = None  # what the autosave restored at the last load, in words
        self._close_hooks: list = []
        self.setWindowTitle("corrkit")
        self.resize(1400, 800)
        self.setAcceptDrops(True)
        self._build_views()
        self._build_status()
        self.files = FileCommands(self)
        self.landmark_panel = LandmarkPanel(self.model, self.interaction, app.correction)
        self.landmark_dock = self.add_dock("Landmarks", self.landmark_panel, Qt.DockWidgetArea.RightDockWidgetArea)
        self.autosaver = Autosaver(self, enabled=autosave)
        self._wire()
        self._on_legend()

    # ------------------------------------------------------------------------------------------
    # construction
    # ------------------------------------------------------------------------------------------
    def _build_views(self) -> None:
        self.view_pair = ViewPair(lambda: self.actions is not None and self.actions["link"].isChecked(),
                                  self._schedule_autosave)
        self.panels, self.views, self.splitter = self.view_pair.panels, self.view_pair.views, self.view_pair.splitter
        self.legend = LegendWidget()
        self.banner = Banner()
        central = QWidget()
        lay = QVBoxLayout(central)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setSpacing(2)
        lay.addWidget(self.banner)
        lay.addWidget(self.splitter, 1)
        lay.addWidget(self.legend)
        self.setCentralWidget(central)

    def _build_status(self) -> None:
        self.status_bar = StatusBar(self.statusBar(), self.cancel_work)
        self.status_label = self.status_bar.label
        self.result_label = self.status_bar.result_label
        self.progress = self.status_bar.progress
        self.cancel_button = self.status_bar.cancel_button

    def add_dock(self, title: str, widget: QWidget, area=Qt.DockWidgetArea.RightDockWidgetArea) -> QDockWidget:
        """Add a dockable panel; its show/hide toggle joins the View menu when the menus are built."""
        dock = QDockWidget(title, self)
        dock.setObjectName(title.replace(" ", "_"))
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    def attach_actions(self, actions) -> None:
        """Take the :class:`~.actions.ActionSet` (built from the table) and add the docks' toggles."""
        self.actions = actions
        view_menu = actions.menus["View"]
        view_menu.addSeparator()
        for dock in self.findChildren(QDockWidget):
            view_menu.addAction(dock.toggleViewAction())
        self.colouring.events.mode.connect(self._on_mode)
        self._update_actions()

    def add_close_hook(self, fn) -> None:
        """Call ``fn()`` when the window closes (after the autosave was written)."""
        self._close_hooks.append(fn)

    def _wire(self) -> None:
        for side, view in enumerate(self.views):
            view.picked.connect(functools.partial(self.on_pick, side))
            view.pickMissed.connect(functools.partial(self.interaction.miss, side))
        m, app = self.model, self.app
        m.events.landmarks.connect(self._on_landmarks_changed)
        m.events.map.connect(self._update_actions)
        m.events.ground_truth.connect(self._update_actions)
        m.events.dirty.connect(self._update_title)
        self.interaction.events.changed.connect(self._update_markers)
        self.interaction.events.status.connect(self.status)
        self.colouring.events.colors.connect(self._on_colors)
        self.colouring.events.legend.connect(self._on_legend)
        self.landmark_panel.error.connect(self.show_error)
        ld = self.loader.events
        ld.replacing.connect(self._on_replacing)
        ld.shapes.connect(self._on_shapes)
        ld.loaded.connect(self._on_loaded)
        ld.eigen_ready.connect(self.eigenReady.emit)
        ld.message.connect(self._on_message)
        ld.notes.connect(self._on_load_notes)
        ld.status.connect(self.status)
        t = app.tasks.events
        t.progress.connect(self._on_progress)
        t.failed.connect(self._on_task_failed)
        for signal in (t.finished, t.failed, t.cancelled):
            signal.connect(self._hide_progress)

    # ------------------------------------------------------------------------------------------
    # messages
    # ------------------------------------------------------------------------------------------
    @property
    def interactive(self) -> bool:
        """False for screenshots and scripts: messages go to stderr, questions take their defaults."""
        return self.dialogs.interactive

    @interactive.setter
    def interactive(self, on: bool) -> None:
        self.dialogs.interactive = bool(on)

    @property
    def messages(self) -> list[tuple[str, str]]:
        """Every message shown or noted, as ``(level, text)``."""
        return self.dialogs.messages

    def show_error(self, text: str, details: str = "") -> None:
        """Show an error (dialog when interactive, stderr otherwise); the session is untouched."""
        self.status(text)
        self.dialogs.error(text, details)

    def show_warning(self, text: str) -> None:
        """Show a warning (dialog when interactive)."""
        self.dialogs.warning(text)

    def status(self, text: str) -> None:
        """Replace the status-bar message."""
        self.status_bar.message(text)

    def show_result(self, text: str) -> None:
        """Keep ``text`` (a run's result line) in the status bar until the next result ("" hides it)."""
        self.status_bar.result(text)

    def _on_message(self, level: str, text: str) -> None:
        if level == "warning":
            self.show_warning(text)
        else:
            self.dialogs.note(level, text)

    # ------------------------------------------------------------------------------------------
    # loading and tasks
    # ------------------------------------------------------------------------------------------
    def open_pair(self, source, target, map=None, gt=None, landmarks=None, **cleaning) -> int:  # noqa: A002
        """Load a pair off the UI thread; returns the task id. The current session stays until it succeeds.

        ``cleaning``: ``keep_largest_component``/``min_component`` (:meth:`.loading.Loader.open_pair`).
        """
        task = self.loader.open_pair(source, target, map=map, gt=gt, landmarks=landmarks, **cleaning)
        self._show_progress(f"Loading {Path(source).name} and {Path(target).name}…", 0)
        return task

    @property
    def loading(self) -> bool:
        """True while a pair is being loaded (until its result is applied or it failed)."""
        return self.loader.loading

    @property
    def busy(self) -> bool:
        """True while a load, precomputation, error map or pick read-out has not been applied yet."""
        return self.app.busy

    def _on_replacing(self) -> None:
        if self.loader.session_paths is not None:
            self.write_autosave()

    def _on_shapes(self, res) -> None:
        for side, shape in enumerate((res.source, res.target)):
            view = self.views[side]
            view.title = f"{SIDE_NAMES[side].capitalize()}: {shape.path.name if shape.path else shape.name}"
            cloud = shape.is_point_cloud  # drawn as points (corrkit_app.point_render)
            view.info = f"{shape.n_vertices} {'points' if cloud else 'vertices'}"
            view.set_shape(shape.vertices, None if cloud else shape.faces,
                           np.broadcast_to(_colors.NEUTRAL, (shape.n_vertices, 3)), shape.normals if cloud else None)
        home = home_rotation(res.source.vertices)
        for view in self.views:
            view.set_home_rotation(home)

    def _on_loaded(self, res) -> None:
        session = getattr(getattr(self, "workbench", None), "pending_session", None)  # its landmarks win
        self._restored = self.autosaver.restore(res.request.landmarks if res.landmarks is not None else None, session)
        self._update_markers()
        self._update_actions()
        self._update_title()
        self.loaded.emit()
        if self.loader.eigen_k > 0:
            self._show_progress("Spectral precomputation…", 0)

    def _on_load_notes(self, lines: list[str]) -> None:
        # One non-modal banner per load: the meshes' warnings, then what the autosave restored.
        restored, self._restored = self._restored, None
        for line in lines:
            self.dialogs.note("warning", line)
        names = f"{self.model.source.name} and {self.model.target.name}"
        lines = merge_equal_notes(lines)  # one note for both files when they say the same
        if lines:
            self.banner.show_messages("warning", f"Loaded {names}, with {len(lines)} "
                                      f"note{'s' if len(lines) > 1 else ''}:", lines + ([restored] if restored else []))
        elif restored:
            self.banner.show_messages("info", f"Loaded {names}.", [restored])
        else:
            self.banner.dismiss()

    @guarded
    def cancel_work(self) -> None:
        """Cancel loading / precomputation / error colours; the session stays as it was."""
        self.app.cancel_work()
        self._hide_progress()
        self.status("Cancelled.")

    def _show_progress(self, text: str, fraction: float) -> None:
        self.status_bar.show_progress(text, fraction)

    def _hide_progress(self, *_) -> None:
        if not self.app.tasks.foreground_busy:
            self.status_bar.hide_progress()

    def _on_progress(self, task_id: int, text: str, fraction: float) -> None:
        if self.app.tasks.shows_progress(task_id):
            self._show_progress(text, fraction)

    def _on_task_failed(self, task_id: int, message: str, details: str) -> None:
        self.show_error(message, details)

    # ------------------------------------------------------------------------------------------
    # colours, legend, markers, title
    # ------------------------------------------------------------------------------------------
    @guarded
    def set_color_mode(self, mode: str) -> None:
        """``"correspondence"``, ``"error"`` (needs ground truth) or ``"plain"``."""
        self.colouring.set_mode(mode)
        self._schedule_autosave()

    def _on_mode(self, mode: str) -> None:
        if self.actions is not None:
            self.actions[f"mode_{mode}"].setChecked(True)

    def _on_colors(self) -> None:
        c = self.colouring
        self.views[SOURCE].set_colors(c.source_view_colors)
        self.views[TARGET].set_colors(c.target_view_colors)

    def _on_legend(self) -> None:
        kind, text, vmax = self.colouring.legend()
        if kind == "correspondence":
            self.legend.show_correspondence(text)
        elif kind == "error":
            self.legend.show_error(vmax, text)
        elif kind == "confidence":
            self.legend.show_confidence(text)
        else:
            self.legend.show_text(text)

    def _update_markers(self) -> None:
        if not self.model.has_pair:
            return
        for side, view in enumerate(self.views):
            verts, cols, scales, labels = self.interaction.markers(side)
            view.set_markers(verts, cols, scales)
            view.set_labels(labels)

    def _on_landmarks_changed(self) -> None:
        self._update_markers()
        self._update_title()
        self._update_actions()
        self._schedule_autosave()

    def _update_actions(self) -> None:
        if self.actions is None:
            return
        m = self.model
        self.actions.update_enabled(m.has_pair, m.p2p is not None)
        self.actions["mode_error"].setEnabled(self.colouring.available("error"))
        self.actions["mode_confidence"].setEnabled(self.colouring.available("confidence"))

    def _update_title(self, *_) -> None:
        m = self.model
        if not m.has_pair:
            self.setWindowTitle("corrkit")
            return
        star = " *" if m.dirty else ""
        self.setWindowTitle(f"corrkit — {m.source.name} ↔ {m.target.name}{star}")

    # ------------------------------------------------------------------------------------------
    # clicks and keys
    # ------------------------------------------------------------------------------------------
    @guarded
    def on_pick(self, side: int, vertex: int) -> None:
        """A click hit ``vertex`` (cleaned) on ``side``: explore, add or move a landmark."""
        m = self.model
        if not m.has_pair:
            return
        view = self.views[side]
        k = landmark_at(view.vertices, m.landmark_clean(side), vertex, view.marker_radius)
        self.interaction.click(side, vertex, None if k is None else m.landmarks[k])

    def set_landmark_mode(self, on: bool) -> None:
        """Toggle landmark mode (clicks add pairs instead of exploring the map)."""
        self.interaction.set_landmark_mode(on)
        self._schedule_autosave()

    @guarded
    def delete_selected_landmark(self) -> None:
        """Delete the selected landmark (undoable)."""
        if self.model.selected_uid is not None:
            self.model.delete_landmark(self.model.selected_uid)

    def keyPressEvent(self, event) -> None:  # noqa: N802
        if event.key() == Qt.Key.Key_Escape:
            self.interaction.escape()
            return
        super().keyPressEvent(event)

    def dragEnterEvent(self, event) -> None:  # noqa: N802
        if event.mimeData().hasUrls() and all(u.isLocalFile() for u in event.mimeData().urls()):
            event.acceptProposedAction()
        else:
            event.ignore()

    def dragMoveEvent(self, event) -> None:  # noqa: N802
        self.dragEnterEvent(event)

    def dropEvent(self, event) -> None:  # noqa: N802
        paths = [Path(u.toLocalFile()) for u in event.mimeData().urls()]
        side = self._side_at(event.position())
        event.acceptProposedAction()
        self.files.handle_dropped(paths, side)

    def _side_at(self, pos: QPointF) -> int | None:
        for side, panel in enumerate(self.panels):
            local = panel.mapFrom(self, pos.toPoint())
            if panel.rect().contains(local):
                return side
        return None

    # ------------------------------------------------------------------------------------------
    # autosave
    # ------------------------------------------------------------------------------------------
    def autosave_file(self) -> Path | None:
        """Where this pair's autosave lives (see :mod:`corrkit_app.autosave`)."""
        return self.autosaver.file()

    def write_autosave(self) -> None:
        """Write the autosave file now (no-op without a pair or with autosave off)."""
        self.autosaver.write()

    def _schedule_autosave(self) -> None:
        self.autosaver.schedule()

    # ------------------------------------------------------------------------------------------
    # screenshots, closing
    # ------------------------------------------------------------------------------------------
    def render_all(self) -> None:
        """Render both views now at their own size (:meth:`.view_pair.ViewPair.render_all`)."""
        self.view_pair.render_all()

    def grab_views(self):
        """A QPixmap of both views and the legend as shown (without the reset buttons)."""
        return self.view_pair.grab(self.centralWidget())

    @guarded
    def save_screenshot(self, path) -> bool:
        """Write both views and the legend as a PNG."""
        from corrkit.atomicio import atomic_path

        pm = self.grab_views()
        with atomic_path(path) as tmp:  # a temporary name with the same extension, renamed on success
            if not pm.save(str(tmp)):
                raise CorrkitError("cannot write the screenshot", path=path,
                                   fix="Check the folder exists and is writable.")
        self.status(f"Screenshot saved to {path}.")
        return True

    def closeEvent(self, event) -> None:  # noqa: N802
        m = self.model
        if m.dirty and self.interactive:
            answer = self.dialogs.save_discard_cancel(
                "1 landmark has unsaved changes. Save it before closing?" if len(m.landmarks) == 1 else
                f"{len(m.landmarks)} landmarks have unsaved changes. Save them before closing?"
            )
            if answer == "cancel" or (answer == "save" and not self.files.save_landmarks_default()):
                event.ignore()
                return
            if answer == "discard":
                # Discarding is deliberate: the next start restores the last saved landmarks.
                m.restore_landmarks(list(m.saved_landmarks), list(m.saved_landmarks), m.landmark_path,
                                    m.landmark_one_based)
        self.autosaver.close()
        self.app.shutdown()
        for hook in self._close_hooks:
            hook()
        for v in self.views:
            v.release()
        event.accept()
