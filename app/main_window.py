"""The main window: two linked 3D views, legend, landmark dock, loading, autosave, screenshots.

The window is a view of a :class:`~corrkit_app.model.SessionModel`; later panels (the matching
pipeline and its live plot, app part 2) add docks with :meth:`MainWindow.add_dock` and set the
map with ``window.model.set_map(p2p, label)``.
"""

from __future__ import annotations

import functools
import os
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PySide6.QtCore import QPointF, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QProgressBar,
    QPushButton,
    QSplitter,
    QVBoxLayout,
    QWidget,
)

from corrkit.errors import CorrkitError, LandmarkError

from . import autosave as _autosave
from . import colors as _colors
from .files import (
    MESH_EXTENSIONS,
    classify_drop,
    read_ground_truth,
    read_landmark_files,
    read_map,
    write_landmark_file,
)
from .landmark_panel import LandmarkPanel
from .legend import LegendWidget
from .model import Landmark, SessionModel
from .tasks import TaskRunner
from .view import MeshView

DEFAULT_EIGEN_K = 100
SOURCE, TARGET = 0, 1
SIDE_NAMES = ("source", "target")


@dataclass
class LoadRequest:
    """What to open: mesh paths and optional map, ground truth and landmark files."""

    source: Path
    target: Path
    map: Path | None = None
    gt: list[Path] = field(default_factory=list)
    landmarks: list[Path] = field(default_factory=list)


@dataclass
class LoadResult:
    """Everything a load produced off the UI thread."""

    request: LoadRequest
    source: object
    target: object
    p2p: np.ndarray | None
    gt: object
    landmarks: tuple | None
    source_colors: np.ndarray
    warnings: list[str]


def guarded(method):
    """Run a UI action so that no exception escapes: user errors and bugs become dialogs."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except CorrkitError as exc:
            self.show_error(str(exc))
        except Exception as exc:  # noqa: BLE001 - the app must survive its own bugs
            self.show_error(f"Unexpected error: {type(exc).__name__}: {exc}", traceback.format_exc())
        return None

    return wrapper


class ViewPanel(QWidget):
    """A frame around one view (a place for per-view controls)."""

    def __init__(self, title: str, render_size: tuple[int, int], parent: QWidget | None = None):
        super().__init__(parent)
        self.view = MeshView(title, self, size=render_size)
        self.reset = self.view.reset_button
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.view, 1)


class MainWindow(QMainWindow):
    """The corrkit desktop app window.

    ``interactive=False`` (screenshots, scripted use) sends messages to stderr instead of dialogs.
    ``eigen_k`` eigenpairs per shape are precomputed in the background after loading (0: none).
    """

    loaded = Signal()
    eigenReady = Signal()

    def __init__(
        self,
        interactive: bool = True,
        eigen_k: int = DEFAULT_EIGEN_K,
        autosave: bool = True,
        render_size: tuple[int, int] = (800, 600),
    ):
        super().__init__()
        _warm_up_pymeshlab()
        self.interactive = interactive
        self.eigen_k = int(eigen_k)
        self.autosave_enabled = autosave
        self.messages: list[tuple[str, str]] = []
        self.model = SessionModel(self)
        self.runner = TaskRunner(self)
        self.source_colors: np.ndarray | None = None
        self.color_mode = "correspondence"
        self.pick: tuple[int | None, int | None, int] | None = None  # (source, target, side picked)
        self.pick_error: float | None = None
        self.pending: tuple[int, int] | None = None  # (side, cleaned vertex) in landmark mode
        self._error_cache: tuple | None = None
        self._load_task: int | None = None
        self._eigen_task: int | None = None
        self._error_task: int | None = None
        self._pick_task: int | None = None
        self._syncing = False
        self._closing = False
        self._session_paths: tuple[Path, Path] | None = None
        self._drop_mesh: Path | None = None

        self.setWindowTitle("corrkit")
        self.resize(1400, 800)
        self.setAcceptDrops(True)
        self._build_views(render_size)
        self._build_docks()
        self._build_actions()
        self._build_status()
        self._wire()
        self._autosave_timer = QTimer(self)
        self._autosave_timer.setSingleShot(True)
        self._autosave_timer.setInterval(1000)
        self._autosave_timer.timeout.connect(self.write_autosave)
        self.load_request: LoadRequest | None = None
        self.gt_paths: list[Path] = []
        from .workbench import Workbench  # pipeline dock, live plot, Export menu (app part 2)

        self.workbench = Workbench(self)
        self._update_legend()
        self._update_actions()

    # ------------------------------------------------------------------------------------------
    # construction
    # ------------------------------------------------------------------------------------------
    def _build_views(self, render_size: tuple[int, int]) -> None:
        self.panels = [ViewPanel("Source", render_size), ViewPanel("Target", render_size)]
        self.views = [p.view for p in self.panels]
        self.splitter = QSplitter(Qt.Orientation.Horizontal)
        for p in self.panels:
            self.splitter.addWidget(p)
        self.legend = LegendWidget()
        central = QWidget()
        lay = QVBoxLayout(central)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setSpacing(2)
        lay.addWidget(self.splitter, 1)
        lay.addWidget(self.legend)
        self.setCentralWidget(central)

    def _build_docks(self) -> None:
        self.landmark_panel = LandmarkPanel(self.model)
        self.landmark_dock = self.add_dock("Landmarks", self.landmark_panel, Qt.DockWidgetArea.RightDockWidgetArea)

    def add_dock(self, title: str, widget: QWidget, area=Qt.DockWidgetArea.RightDockWidgetArea) -> QDockWidget:
        """Add a dockable panel (used by the landmark table, and by later pipeline/plot panels)."""
        dock = QDockWidget(title, self)
        dock.setObjectName(title.replace(" ", "_"))
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        if hasattr(self, "menu_view"):
            self.menu_view.addAction(dock.toggleViewAction())
        return dock

    def _action(self, text: str, slot=None, shortcut=None, checkable=False, tip="") -> QAction:
        a = QAction(text, self)
        if shortcut:
            a.setShortcut(QKeySequence(shortcut))
        a.setCheckable(checkable)
        if tip:
            a.setStatusTip(tip)
            a.setToolTip(tip)
        if slot is not None:
            (a.toggled if checkable else a.triggered).connect(slot)
        return a

    def _build_actions(self) -> None:
        A = self._action
        self.act_open = A(
            "&Open pair…", self.ask_open_pair, QKeySequence.StandardKey.Open, tip="Open a source and a target mesh"
        )
        self.act_sample = A("Open &sample pair", self.open_sample)
        self.act_map = A("Load &map…", self.ask_load_map, "Ctrl+M", tip="A pointwise map: one line per target vertex")
        self.act_gt = A(
            "Load &ground truth…", self.ask_load_gt, "Ctrl+G", tip="A map file, or two .vts files (source, target)"
        )
        self.act_lm_load = A(
            "Load &landmarks…", self.ask_load_landmarks, "Ctrl+L", tip="A pair .txt file, or two MeshLab .pp files"
        )
        self.act_lm_save = A("&Save landmarks", self.save_landmarks_default, QKeySequence.StandardKey.Save)
        self.act_lm_save_as = A("Save landmarks &as…", self.ask_save_landmarks, QKeySequence.StandardKey.SaveAs)
        self.act_lm_save_pp = A("Export landmarks as MeshLab .pp…", self.ask_save_landmarks_pp)
        self.act_shot = A("Save s&creenshot…", self.ask_screenshot)
        self.act_quit = A("&Quit", self.close, QKeySequence.StandardKey.Quit)
        self.act_undo = self.model.undo_stack.createUndoAction(self, "&Undo")
        self.act_undo.setShortcut(QKeySequence.StandardKey.Undo)
        self.act_redo = self.model.undo_stack.createRedoAction(self, "&Redo")
        self.act_redo.setShortcut(QKeySequence.StandardKey.Redo)
        self.act_delete = A("&Delete landmark", self.landmark_panel.delete_selected, QKeySequence.StandardKey.Delete)
        self.act_landmark_mode = A(
            "&Landmark mode",
            self.set_landmark_mode,
            "L",
            checkable=True,
            tip="Click a source vertex, then its match on the target, to add a landmark pair",
        )
        self.act_link = A("Lin&k cameras", self.set_linked, "K", checkable=True, tip="Turning one view turns the other")
        self.act_link.setChecked(True)
        self.act_wire = A("&Wireframe", self.set_wireframe, "W", checkable=True)
        self.act_lit = A("S&haded", self.set_lit, "H", checkable=True)
        self.act_lit.setChecked(True)
        self.act_reset = A("&Reset views", self.reset_views, "R")
        self.mode_group = QActionGroup(self)
        self.mode_actions = {}
        for key, text in (
            ("correspondence", "&Correspondence colours"),
            ("error", "&Error colours"),
            ("plain", "&Plain"),
        ):
            a = A(text, checkable=True)
            a.setData(key)
            self.mode_group.addAction(a)
            self.mode_actions[key] = a
        self.mode_actions["correspondence"].setChecked(True)
        self.mode_group.triggered.connect(lambda a: self.set_color_mode(a.data()))

        mb = self.menuBar()
        m = mb.addMenu("&File")
        for a in (
            self.act_open,
            self.act_sample,
            None,
            self.act_map,
            self.act_gt,
            None,
            self.act_lm_load,
            self.act_lm_save,
            self.act_lm_save_as,
            self.act_lm_save_pp,
            None,
            self.act_shot,
            None,
            self.act_quit,
        ):
            m.addSeparator() if a is None else m.addAction(a)
        m = mb.addMenu("&Edit")
        for a in (self.act_undo, self.act_redo, None, self.act_landmark_mode, self.act_delete):
            m.addSeparator() if a is None else m.addAction(a)
        self.menu_view = mb.addMenu("&View")
        for a in (self.act_link, self.act_wire, self.act_lit, self.act_reset, None, *self.mode_actions.values(), None):
            self.menu_view.addSeparator() if a is None else self.menu_view.addAction(a)
        self.menu_view.addAction(self.landmark_dock.toggleViewAction())
        tb = self.addToolBar("Main")
        tb.setObjectName("main_toolbar")
        for a in (
            self.act_open,
            None,
            self.act_landmark_mode,
            self.act_undo,
            self.act_redo,
            None,
            self.act_link,
            self.act_wire,
            self.act_reset,
            None,
            *self.mode_actions.values(),
        ):
            tb.addSeparator() if a is None else tb.addAction(a)

    def _build_status(self) -> None:
        sb = self.statusBar()
        self.status_label = QLabel("Open a pair of meshes (File > Open pair, or drop two files here).")
        sb.addWidget(self.status_label, 1)
        self.progress = QProgressBar()
        self.progress.setMaximumWidth(220)
        self.progress.setTextVisible(True)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.clicked.connect(self.cancel_work)
        sb.addPermanentWidget(self.progress)
        sb.addPermanentWidget(self.cancel_button)
        self.progress.hide()
        self.cancel_button.hide()

    def _wire(self) -> None:
        for side, view in enumerate(self.views):
            view.picked.connect(functools.partial(self.on_pick, side))
            view.pickMissed.connect(functools.partial(self.on_pick_missed, side))
            view.cameraChanged.connect(functools.partial(self._on_camera_changed, side))
        m = self.model
        m.landmarksChanged.connect(self._on_landmarks_changed)
        m.selectionChanged.connect(self._update_markers)
        m.mapChanged.connect(self._on_map_changed)
        m.dirtyChanged.connect(lambda _d: self._update_title())
        self.landmark_panel.moveRequested.connect(self._on_move_requested)
        self.landmark_panel.error.connect(self.show_error)
        r = self.runner
        r.progress.connect(self._on_progress)
        r.finished.connect(self._on_task_finished)
        r.failed.connect(self._on_task_failed)
        r.cancelled.connect(self._on_task_cancelled)

    # ------------------------------------------------------------------------------------------
    # messages
    # ------------------------------------------------------------------------------------------
    def show_error(self, text: str, details: str = "") -> None:
        """Show an error (dialog when interactive, stderr otherwise); the session is untouched."""
        self.messages.append(("error", text))
        if details:
            print(details, file=sys.stderr)
        self.status(text)
        if self.interactive:
            QMessageBox.critical(self, "corrkit", text)
        else:
            print(f"corrkit-app: error: {text}", file=sys.stderr)

    def show_warning(self, text: str) -> None:
        """Show a warning (dialog when interactive)."""
        self.messages.append(("warning", text))
        if self.interactive:
            QMessageBox.warning(self, "corrkit", text)
        else:
            print(f"corrkit-app: warning: {text}", file=sys.stderr)

    def ask(self, text: str, buttons, default) -> QMessageBox.StandardButton:
        """Ask a question (non-interactive windows take ``default``)."""
        if not self.interactive:
            return default
        return QMessageBox.question(self, "corrkit", text, buttons, default)

    def status(self, text: str) -> None:
        """Replace the status-bar message."""
        self.status_label.setText(text)

    # ------------------------------------------------------------------------------------------
    # loading
    # ------------------------------------------------------------------------------------------
    @guarded
    def ask_open_pair(self) -> None:
        """File > Open pair: choose the source, then the target."""
        filt = "Meshes (*.off *.ply *.obj *.stl);;All files (*)"
        start = str(self.model.source.path.parent) if self.model.has_pair and self.model.source.path else ""
        s, _ = QFileDialog.getOpenFileName(self, "Open source mesh", start, filt)
        if not s:
            return
        t, _ = QFileDialog.getOpenFileName(self, "Open target mesh", str(Path(s).parent), filt)
        if t:
            self.open_pair(s, t)

    @guarded
    def open_sample(self) -> None:
        """Open the bundled sample pair (with its ground truth and landmarks)."""
        from .files import sample_pair

        s, t, gt, lm = sample_pair()
        self.open_pair(s, t, gt=[gt] if gt else None, landmarks=[lm] if lm else None)

    def open_pair(self, source, target, map=None, gt=None, landmarks=None) -> int:  # noqa: A002
        """Load a pair off the UI thread; returns the task id. The current session stays until it succeeds."""
        req = LoadRequest(
            Path(source),
            Path(target),
            Path(map) if map else None,
            [Path(p) for p in (gt or [])],
            [Path(p) for p in (landmarks or [])],
        )
        if self._load_task is not None:
            self.runner.cancel(self._load_task)
        self.runner.cancel(self._eigen_task)
        self._load_task = self.runner.start(functools.partial(_load_pair, req), "load", capture_warnings=True)
        self._show_progress(f"Loading {req.source.name} and {req.target.name}…", 0)
        return self._load_task

    def _apply_load(self, res: LoadResult) -> None:
        if self.autosave_enabled and self._session_paths is not None:
            self.write_autosave()
        self._clear_pick()
        self.pending = None
        m = self.model
        self.source_colors = None  # no recolouring until the views hold the new meshes
        self._error_cache = None
        m.set_pair(res.source, res.target)
        self.load_request = res.request
        self.gt_paths = list(res.request.gt)
        self._session_paths = (res.request.source.resolve(), res.request.target.resolve())
        for side, shape in enumerate((res.source, res.target)):
            view = self.views[side]
            view.title = f"{SIDE_NAMES[side].capitalize()}: {shape.path.name if shape.path else shape.name}"
            view.info = f"{shape.n_vertices} vertices"
            view.set_shape(shape.vertices, shape.faces, _colors.NEUTRAL[None].repeat(shape.n_vertices, 0))
        home = _home_rotation(res.source.vertices)
        for view in self.views:
            view.camera.home_R = home
            view.camera.reset()
        self.source_colors = res.source_colors
        if res.p2p is not None:
            m.set_map(res.p2p, res.request.map.name)
        if res.gt is not None:
            m.set_ground_truth(res.gt)
        explicit = None
        if res.landmarks is not None:
            pairs, names, notes = res.landmarks
            m.set_landmarks(pairs, names, undoable=False)
            m.mark_saved(res.request.landmarks[0] if len(res.request.landmarks) == 1 else None)
            explicit = res.request.landmarks
            if notes:
                self.messages.append(("info", "; ".join(notes)))
        self._restore_autosave(explicit)
        self._update_colors()
        self._update_markers()
        self._update_actions()
        self._update_title()
        for w in res.warnings:
            self.show_warning(w)
        self.status(
            f"Loaded {res.source.name} ({res.source.n_vertices} vertices) and "
            f"{res.target.name} ({res.target.n_vertices} vertices)."
            + (f" Map: {m.display_map_label}." if m.display_map is not None else " No map loaded.")
        )
        self.loaded.emit()
        if self.eigen_k > 0:
            self._start_eigen()

    def _start_eigen(self) -> None:
        src, tgt, k = self.model.source, self.model.target, self.eigen_k

        def run(ctx):
            from .spectral_worker import ensure_eigenbases

            ctx.report(f"Eigenbases of {src.name} and {tgt.name} (k={k})…", 0.0)
            # in a child process: the solver holds the GIL for seconds (see spectral_worker)
            ensure_eigenbases((src, tgt), k, lambda: ctx.cancelled)
            ctx.report(f"Eigenbasis of {src.name} (k={k})…", 0.0)
            src.eigenbasis(k)
            ctx.report(f"Eigenbasis of {tgt.name} (k={k})…", 0.5)
            tgt.eigenbasis(k)
            return (src, tgt)

        self._eigen_task = self.runner.start(run, "eigen")
        self._show_progress("Spectral precomputation…", 0)

    @guarded
    def cancel_work(self) -> None:
        """Cancel loading / precomputation; the session stays as it was."""
        for t in (self._load_task, self._eigen_task, self._error_task):
            self.runner.cancel(t)
        self._load_task = self._eigen_task = None
        if self._error_task is not None:
            self._error_task = None
            if self.color_mode == "error":
                self.set_color_mode("correspondence")
        self._hide_progress()
        self.status("Cancelled.")

    def _show_progress(self, text: str, fraction: float) -> None:
        self.progress.show()
        self.cancel_button.show()
        if fraction < 0:
            self.progress.setRange(0, 0)
        else:
            self.progress.setRange(0, 100)
            self.progress.setValue(int(100 * fraction))
        self.progress.setFormat(text if len(text) < 40 else text[:38] + "…")
        self.progress.setToolTip(text)
        self.status(text)

    def _hide_progress(self) -> None:
        if not any(t is not None for t in (self._load_task, self._eigen_task, self._error_task)):
            self.progress.hide()
            self.cancel_button.hide()

    @property
    def busy(self) -> bool:
        """True while a load, precomputation, error map or pick read-out has not been applied yet."""
        return any(t is not None for t in (self._load_task, self._eigen_task, self._error_task, self._pick_task))

    @property
    def loading(self) -> bool:
        """True while a pair is being loaded (until its result is applied or it failed)."""
        return self._load_task is not None

    def _on_progress(self, task_id: int, text: str, fraction: float) -> None:
        if task_id in (self._load_task, self._eigen_task, self._error_task):
            self._show_progress(text, fraction)

    def _on_task_finished(self, task_id: int, result) -> None:
        try:
            if task_id == self._load_task:
                self._load_task = None
                self._apply_load(result)
            elif task_id == self._eigen_task:
                self._eigen_task = None
                if result[0] is self.model.source:
                    self.status("Spectral precomputation done.")
                    self.eigenReady.emit()
            elif task_id == self._error_task:
                self._error_task = None
                self._apply_error_result(result)
            elif task_id == self._pick_task:
                self._pick_task = None
                self._apply_pick_error(result)
        except CorrkitError as exc:
            self.show_error(str(exc))
        except Exception as exc:  # noqa: BLE001
            self.show_error(f"Unexpected error: {type(exc).__name__}: {exc}", traceback.format_exc())
        finally:
            self._hide_progress()

    def _on_task_failed(self, task_id: int, message: str, details: str) -> None:
        known = task_id in (self._load_task, self._eigen_task, self._error_task, self._pick_task)
        if task_id == self._load_task:
            self._load_task = None
        elif task_id == self._eigen_task:
            self._eigen_task = None
        elif task_id == self._error_task:
            self._error_task = None
        elif task_id == self._pick_task:
            self._pick_task = None
        self._hide_progress()
        if known:
            self.show_error(message, details)

    def _on_task_cancelled(self, task_id: int) -> None:
        for name in ("_load_task", "_eigen_task", "_error_task", "_pick_task"):
            if getattr(self, name) == task_id:
                setattr(self, name, None)
        self._hide_progress()

    # --- map, ground truth, landmarks files ---------------------------------------------------------
    def _require_pair(self) -> None:
        if not self.model.has_pair:
            raise CorrkitError("no shapes are loaded", fix="Open a pair first (File > Open pair).")

    @guarded
    def ask_load_map(self) -> None:
        """File > Load map."""
        self._require_pair()
        p, _ = QFileDialog.getOpenFileName(
            self, "Load map", self._start_dir(), "Maps (*.txt *.map *.npy *.p2p);;All files (*)"
        )
        if p:
            self.load_map(p)

    @guarded
    def load_map(self, path) -> None:
        """Read a pointwise map (file vertex order) and show it."""
        self._require_pair()
        p2p = read_map(path, self.model.source, self.model.target)
        self.model.set_map(p2p, Path(path).name)
        self.status(f"Map {Path(path).name} loaded.")

    @guarded
    def ask_load_gt(self) -> None:
        """File > Load ground truth (one map file or two .vts files)."""
        self._require_pair()
        paths, _ = QFileDialog.getOpenFileNames(
            self,
            "Load ground truth: a map file, or the source and target .vts files",
            self._start_dir(),
            "Ground truth (*.vts *.txt *.map *.npy);;All files (*)",
        )
        if paths:
            self.load_ground_truth(_order_vts(paths, self.model))

    @guarded
    def load_ground_truth(self, paths) -> None:
        """Read ground truth (one map file, or source and target ``.vts`` files in that order)."""
        self._require_pair()
        gt = read_ground_truth([Path(p) for p in paths], self.model.source, self.model.target)
        self.gt_paths = [Path(p) for p in paths]
        self.model.set_ground_truth(gt)
        self._error_cache = None
        self._update_colors()
        self._update_actions()
        self.status(f"Ground truth {gt.label} loaded ({len(gt.target)} points).")

    @guarded
    def ask_load_landmarks(self) -> None:
        """File > Load landmarks (a pair .txt, or two .pp files)."""
        self._require_pair()
        paths, _ = QFileDialog.getOpenFileNames(
            self,
            "Load landmarks: one pair file, or the two MeshLab .pp files",
            self._start_dir(),
            "Landmarks (*.txt *.pp);;All files (*)",
        )
        if paths:
            self.load_landmarks(paths)

    @guarded
    def load_landmarks(self, paths) -> None:
        """Replace the landmarks by those in a pair file or two ``.pp`` files (undoable)."""
        import warnings

        self._require_pair()
        paths = [Path(p) for p in paths]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pairs, names, notes = read_landmark_files(paths, self.model.source, self.model.target)
        self.model.set_landmarks(pairs, names, text=f"load landmarks from {paths[0].name}")
        self.model.mark_saved(paths[0] if len(paths) == 1 else None)
        for w in caught:
            self.show_warning(str(w.message))
        self.status(f"{len(pairs)} landmarks loaded." + (" " + "; ".join(notes) if notes else ""))

    def _start_dir(self) -> str:
        s = self.model.source
        return str(s.path.parent) if s is not None and s.path else ""

    @guarded
    def save_landmarks_default(self) -> bool:
        """File > Save: to the last landmark file, else ask."""
        if self.model.landmark_path is not None and self.model.landmark_path.suffix.lower() != ".pp":
            return bool(self.save_landmarks(self.model.landmark_path))
        return bool(self.ask_save_landmarks())

    @guarded
    def ask_save_landmarks(self) -> bool:
        """File > Save landmarks as (pair .txt)."""
        self._require_pair()
        default = self.model.landmark_path or (
            Path(self._start_dir() or ".") / f"{self.model.source.name}--{self.model.target.name}_landmarks.txt"
        )
        p, _ = QFileDialog.getSaveFileName(self, "Save landmarks", str(default), "Landmark pairs (*.txt)")
        if not p:
            return False
        return bool(self.save_landmarks(p))

    @guarded
    def save_landmarks(self, path) -> bool:
        """Write the landmarks as a pair text file (0-based file indices)."""
        self._require_pair()
        pairs, names = self.model.landmark_arrays()
        try:
            write_landmark_file(path, pairs, names)
        except OSError as exc:
            raise LandmarkError(f"cannot write the landmark file ({exc.strerror})", path=path) from None
        self.model.mark_saved(Path(path))
        self.write_autosave()
        self.status(f"{len(pairs)} landmarks saved to {path}.")
        return True

    @guarded
    def ask_save_landmarks_pp(self) -> bool:
        """File > Export landmarks as two MeshLab .pp files (asks for both names)."""
        self._require_pair()
        m = self.model
        paths = []
        for shape, label in ((m.source, "source"), (m.target, "target")):
            default = (shape.path.parent if shape.path else Path(".")) / f"{shape.name}_picked_points.pp"
            p, _ = QFileDialog.getSaveFileName(
                self, f"Save the {label}'s PickPoints file", str(default), "MeshLab PickPoints (*.pp)"
            )
            if not p:
                return False
            paths.append(p)
        return bool(self.save_landmarks_pp(*paths))

    @guarded
    def save_landmarks_pp(self, source_pp, target_pp) -> bool:
        """Write the landmarks as two MeshLab ``.pp`` files, paired by name."""
        from corrkit.pickpoints import write_pp_pair

        self._require_pair()
        pairs, names = self.model.landmark_arrays()
        try:
            write_pp_pair(source_pp, target_pp, pairs, names, self.model.source, self.model.target)
        except OSError as exc:
            raise LandmarkError(f"cannot write the PickPoints file ({exc.strerror})", path=source_pp) from None
        self.model.mark_saved(None)
        self.write_autosave()
        self.status(f"{len(pairs)} landmarks saved to {Path(source_pp).name} and {Path(target_pp).name}.")
        return True

    # --- drag and drop ---------------------------------------------------------------------------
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
        self.handle_dropped(paths, side)

    def _side_at(self, pos: QPointF) -> int | None:
        for side, panel in enumerate(self.panels):
            local = panel.mapFrom(self, pos.toPoint())
            if panel.rect().contains(local):
                return side
        return None

    @guarded
    def handle_dropped(self, paths: list[Path], side: int | None = None) -> None:
        """Open whatever was dropped: two meshes (source first), one mesh onto a view, a map, landmarks, .vts."""
        kinds = classify_drop(paths)
        if kinds["other"]:
            raise CorrkitError(
                f"cannot open {kinds['other'][0].name}: unknown file type",
                fix=f"Drop meshes ({', '.join(MESH_EXTENSIONS)}), maps, landmark files (.txt, .pp) or .vts files.",
            )
        meshes = kinds["meshes"]
        if len(meshes) > 2:
            raise CorrkitError("drop at most two meshes (source and target)")
        if len(meshes) == 2:
            self.open_pair(
                meshes[0],
                meshes[1],
                map=(kinds["maps"] or [None])[0],
                landmarks=kinds["landmarks"] or None,
                gt=kinds["vts"] or None,
            )
            return
        if len(meshes) == 1:
            if self.model.has_pair and side is not None:
                s, t = self.model.source.path, self.model.target.path
                self.open_pair(meshes[0] if side == SOURCE else s, meshes[0] if side == TARGET else t)
            elif self._drop_mesh is not None:
                first, self._drop_mesh = self._drop_mesh, None
                self.open_pair(first, meshes[0])
            else:
                self._drop_mesh = meshes[0]
                self.status(f"Source {meshes[0].name} noted; now drop the target mesh.")
            return
        if kinds["maps"]:
            self.load_map(kinds["maps"][0])
        if kinds["vts"]:
            self.load_ground_truth(_order_vts(kinds["vts"], self.model))
        if kinds["landmarks"]:
            self.load_landmarks(kinds["landmarks"])

    # ------------------------------------------------------------------------------------------
    # colours and legend
    # ------------------------------------------------------------------------------------------
    @guarded
    def set_color_mode(self, mode: str) -> None:
        """``"correspondence"``, ``"error"`` (needs ground truth) or ``"plain"``."""
        if mode == "error" and not (self.model.gt is not None and self.model.display_map is not None):
            self.mode_actions[self.color_mode].setChecked(True)
            raise CorrkitError(
                "error colours need a map and ground truth", fix="Load ground truth first (File > Load ground truth)."
            )
        self.color_mode = mode
        self.mode_actions[mode].setChecked(True)
        self._update_colors()
        self._schedule_autosave()

    def set_error_values(self, p2p, errors, per_vertex) -> None:
        """Error colours for map ``p2p`` computed elsewhere (the pipeline's worker), used when it is shown."""
        cols, vmax = _colors.error_colors(per_vertex)
        self._error_cache = ((id(p2p), id(self.model.gt)), cols, vmax, float(np.mean(errors)), len(errors))

    def _on_map_changed(self) -> None:
        m = self.model
        if self._error_cache is not None and self._error_cache[0] != (id(m.display_map), id(m.gt)):
            self._error_cache = None
        if self.pick is not None:
            side = self.pick[2]
            v = self.pick[side]
            self._clear_pick()
            if v is not None and self.model.has_pair:
                self._explore_pick(side, v)
        self._update_colors()
        self._update_actions()

    def _update_colors(self) -> None:
        m = self.model
        if not m.has_pair or self.source_colors is None:
            self._update_legend()
            return
        neutral_s = _colors.NEUTRAL[None].repeat(m.source.n_vertices, 0)
        neutral_t = _colors.NEUTRAL[None].repeat(m.target.n_vertices, 0)
        mode = self.color_mode
        if mode == "error" and (m.gt is None or m.display_map is None):
            mode = self.color_mode = "correspondence"
            self.mode_actions[mode].setChecked(True)
        if mode == "correspondence":
            self.views[SOURCE].set_colors(self.source_colors)
            dm = m.display_map
            self.views[TARGET].set_colors(_colors.pull_back(self.source_colors, dm) if dm is not None else neutral_t)
        elif mode == "plain":
            self.views[SOURCE].set_colors(neutral_s)
            self.views[TARGET].set_colors(neutral_t)
        else:
            key = (id(m.display_map), id(m.gt))
            if self._error_cache is not None and self._error_cache[0] == key:
                self.views[SOURCE].set_colors(neutral_s)
                self.views[TARGET].set_colors(self._error_cache[1])
            else:
                self._start_error_task(key)
        self._update_legend()

    def _start_error_task(self, key) -> None:
        m = self.model
        src, tgt, p2p, gt = m.source, m.target, m.display_map, m.gt
        self.runner.cancel(self._error_task)

        def run(ctx):
            from scipy.spatial import cKDTree

            from .geodesic import pair_distances

            ctx.report("Geodesic errors…", 0.0)
            d = pair_distances(src, gt.source, p2p[gt.target], progress=lambda f: ctx.report("Geodesic errors…", f))
            err = d / np.sqrt(src.area)
            per_vertex = np.full(tgt.n_vertices, np.nan)
            per_vertex[gt.target] = err
            missing = np.flatnonzero(np.isnan(per_vertex))
            if len(missing):
                _, k = cKDTree(tgt.vertices[gt.target]).query(tgt.vertices[missing])
                per_vertex[missing] = err[k]
            return key, err, per_vertex

        self._error_task = self.runner.start(run, "errors")
        self._show_progress("Geodesic errors…", 0)

    def _apply_error_result(self, result) -> None:
        key, err, per_vertex = result
        m = self.model
        if key != (id(m.display_map), id(m.gt)):
            return
        cols, vmax = _colors.error_colors(per_vertex)
        self._error_cache = (key, cols, vmax, float(np.mean(err)), len(err))
        if self.color_mode == "error":
            self._update_colors()

    def _update_legend(self) -> None:
        m = self.model
        lm_note = " Landmarks: named spheres, one colour per pair on both shapes." if m.landmarks else ""
        if not m.has_pair:
            self.legend.show_text("No shapes loaded.")
        elif self.color_mode == "correspondence":
            if m.display_map is not None:
                self.legend.show_correspondence(
                    "Source coloured by position (principal axes → red, green, blue). Each target point takes "
                    "the colour of its matched source point, so equal colours mean matched. "
                    f"Map: {m.display_map_label}." + lm_note
                )
            else:
                self.legend.show_correspondence(
                    "Source coloured by position (principal axes → red, green, blue). No map loaded: the "
                    "target is grey (File > Load map)." + lm_note
                )
        elif self.color_mode == "error":
            if self._error_cache is not None:
                _, _, vmax, mean, count = self._error_cache
                spread = "" if m.gt.dense is not None else ", spread to the nearest ground-truth point"
                self.legend.show_error(
                    vmax,
                    f"Geodesic error on the target, in units of √area of the source (mean {mean:.4f} over "
                    f"{count} ground-truth points{spread}). Map: {m.display_map_label}.",
                )
            else:
                self.legend.show_text("Computing geodesic errors…")
        else:
            self.legend.show_text("Plain colours." + lm_note)

    # ------------------------------------------------------------------------------------------
    # markers and picking
    # ------------------------------------------------------------------------------------------
    def _update_markers(self) -> None:
        m = self.model
        if not m.has_pair:
            return
        sel = m.selected_uid
        for side, view in enumerate(self.views):
            verts, cols, scales, labels = [], [], [], []
            clean = m.landmark_clean(side)
            for lm, v in zip(m.landmarks, clean, strict=True):
                c = _colors.landmark_color(lm.uid - 1)
                verts.append(int(v))
                cols.append(c)
                scales.append(1.6 if lm.uid == sel else 1.0)
                labels.append((int(v), lm.name, c))
            if self.pick is not None and self.pick[side] is not None:
                verts.append(self.pick[side])
                cols.append(_colors.PICK_COLOR)
                scales.append(0.9)
            if self.pending is not None and self.pending[0] == side:
                verts.append(self.pending[1])
                cols.append(_colors.PENDING_COLOR)
                scales.append(1.3)
            view.set_markers(np.array(verts, dtype=np.int64), np.array(cols).reshape(-1, 3), np.array(scales))
            view.set_labels(labels)
        self._update_legend()

    def _clear_pick(self) -> None:
        self.pick = None
        self.pick_error = None
        self._pick_task = None

    @guarded
    def on_pick(self, side: int, vertex: int) -> None:
        """A click hit ``vertex`` (cleaned) on ``side``: explore, add or move a landmark."""
        if not self.model.has_pair:
            return
        move_side = self.landmark_panel.move_side()
        if move_side is not None and self.model.selected_uid is not None:
            if side != move_side:
                self.status(f"Click on the {SIDE_NAMES[move_side]} to move the landmark (Esc cancels).")
                return
            self.model.move_landmark(self.model.selected_uid, side, vertex)
            self.landmark_panel.cancel_move()
            self.status(f"Landmark moved to {SIDE_NAMES[side]} vertex {self._file_index(side, vertex)}.")
            return
        hit = self._landmark_at(side, vertex)
        if self.act_landmark_mode.isChecked():
            if hit is not None and self.pending is None:
                self.model.select(hit.uid)
                self.status(f"Landmark {hit.name} selected (source {hit.source}, target {hit.target}).")
                return
            self._landmark_pick(side, vertex)
        else:
            if hit is not None:
                self.model.select(hit.uid)
            self._explore_pick(side, vertex)

    def _landmark_at(self, side: int, vertex: int) -> Landmark | None:
        """The landmark whose marker on ``side`` covers the picked vertex, if any."""
        m = self.model
        if not m.landmarks:
            return None
        clean = m.landmark_clean(side)
        view = self.views[side]
        d = np.linalg.norm(view.vertices[clean] - view.vertices[vertex], axis=1)
        k = int(np.argmin(d))
        return m.landmarks[k] if d[k] <= view.marker_radius else None

    def on_pick_missed(self, side: int) -> None:
        """A click beside the shape clears the explore marker."""
        if self.pick is not None and not self.act_landmark_mode.isChecked():
            self._clear_pick()
            self._update_markers()

    def _file_index(self, side: int, v: int) -> int:
        shape = self.model.source if side == SOURCE else self.model.target
        return int(shape.clean_to_file[v])

    def _explore_pick(self, side: int, vertex: int) -> None:
        m = self.model
        if side == SOURCE:
            s, t = vertex, m.match_of_source(vertex)
        else:
            s, t = m.match_of_target(vertex), vertex
        self.pick = (s, t, side)
        self.pick_error = None
        self._update_markers()
        self.status(self._pick_text())
        self._start_pick_error()

    def _pick_text(self) -> str:
        if self.pick is None:
            return ""
        s, t, side = self.pick
        m = self.model
        parts = []
        if side == SOURCE:
            parts.append(f"source vertex {self._file_index(SOURCE, s)}")
            parts.append(f"→ target vertex {self._file_index(TARGET, t)}" if t is not None else "(no map: no match)")
            if t is not None and m.display_map is not None and int(m.display_map[t]) != s:
                parts.append(f"(nearest preimage; it maps to source {self._file_index(SOURCE, int(m.display_map[t]))})")
        else:
            parts.append(f"target vertex {self._file_index(TARGET, t)}")
            parts.append(f"→ source vertex {self._file_index(SOURCE, s)}" if s is not None else "(no map: no match)")
        if m.gt is not None and t is not None and m.display_map is not None:
            if self.pick_error is not None:
                parts.append(f"· geodesic error {self.pick_error:.4f} √area")
            elif m.gt.source_for_target(t) is None:
                parts.append("· no ground truth at this target vertex")
            else:
                parts.append("· geodesic error …")
        return "Picked " + " ".join(parts) + "  (indices in the files' vertex order, 0-based)"

    def _start_pick_error(self) -> None:
        m = self.model
        if self.pick is None or m.gt is None or m.display_map is None:
            return
        t = self.pick[1]
        if t is None:
            return
        true_s = m.gt.source_for_target(t)
        if true_s is None:
            return
        mapped = int(m.display_map[t])
        src, pick = m.source, self.pick

        def run(ctx):
            from .geodesic import pair_distances

            d = float(pair_distances(src, [true_s], [mapped])[0])
            return pick, d / float(np.sqrt(src.area))

        self._pick_task = self.runner.start(run, "pick-error")

    def _apply_pick_error(self, result) -> None:
        pick, err = result
        if pick == self.pick:
            self.pick_error = err
            self.status(self._pick_text())

    def _landmark_pick(self, side: int, vertex: int) -> None:
        m = self.model
        if self.pending is None or self.pending[0] == side:
            self.pending = (side, vertex)
            other = SIDE_NAMES[1 - side]
            self.status(
                f"{SIDE_NAMES[side].capitalize()} vertex {self._file_index(side, vertex)} chosen; "
                f"now click its match on the {other} (Esc cancels)."
            )
            self._update_markers()
            return
        first_side, first_vertex = self.pending
        self.pending = None
        s, t = (first_vertex, vertex) if first_side == SOURCE else (vertex, first_vertex)
        try:
            lm = m.add_landmark(s, t)
        finally:
            self._update_markers()
        self.status(f"Landmark {lm.name} added: source {lm.source} ↔ target {lm.target}.")

    def set_landmark_mode(self, on: bool) -> None:
        """Toggle landmark mode (clicks add pairs instead of exploring the map)."""
        self.pending = None
        self._clear_pick()
        self.landmark_panel.set_hint(
            "Landmark mode: click a source vertex, then its match on the target."
            if on
            else "Turn on landmark mode (L) to add pairs; select a row to move or delete it."
        )
        if on:
            self.status("Landmark mode: click a vertex on the source, then its match on the target.")
        self._update_markers()

    def _on_move_requested(self, side: int) -> None:
        if side >= 0:
            self.pending = None
            self.status(f"Click the new position on the {SIDE_NAMES[side]} (Esc cancels).")
        self._update_markers()

    def keyPressEvent(self, event) -> None:  # noqa: N802
        if event.key() == Qt.Key.Key_Escape:
            self.pending = None
            self.landmark_panel.cancel_move()
            self._clear_pick()
            self._update_markers()
            self.status("Cancelled.")
            return
        super().keyPressEvent(event)

    def _on_landmarks_changed(self) -> None:
        self._update_markers()
        self._update_title()
        self._update_actions()
        self._schedule_autosave()

    # ------------------------------------------------------------------------------------------
    # cameras and display options
    # ------------------------------------------------------------------------------------------
    def _on_camera_changed(self, side: int) -> None:
        if self._syncing:
            return
        if self.act_link.isChecked():
            other = self.views[1 - side]
            if other.vertices is not None:
                self._syncing = True
                try:
                    other.camera.set_relative_state(self.views[side].camera.relative_state())
                    other.request_render()
                finally:
                    self._syncing = False
        self._schedule_autosave()

    def set_linked(self, on: bool) -> None:
        """Link the cameras (the target follows the source now, and each follows the other later)."""
        if on and self.views[SOURCE].vertices is not None and self.views[TARGET].vertices is not None:
            self._on_camera_changed(SOURCE)
        self._schedule_autosave()

    def reset_views(self) -> None:
        """Reset both cameras."""
        for v in self.views:
            v.camera.reset()
            v.request_render()
        self._schedule_autosave()

    def set_wireframe(self, on: bool) -> None:
        """Show triangle edges in both views."""
        for v in self.views:
            v.set_wireframe(on)
        self._schedule_autosave()

    def set_lit(self, on: bool) -> None:
        """Shaded (lit) or flat colours."""
        for v in self.views:
            v.set_lit(on)
        self._schedule_autosave()

    def _update_actions(self) -> None:
        has = self.model.has_pair
        for a in (
            self.act_map,
            self.act_gt,
            self.act_lm_load,
            self.act_lm_save,
            self.act_lm_save_as,
            self.act_lm_save_pp,
            self.act_landmark_mode,
            self.act_shot,
        ):
            a.setEnabled(has)
        self.mode_actions["error"].setEnabled(has and self.model.gt is not None and self.model.display_map is not None)

    def _update_title(self) -> None:
        m = self.model
        if not m.has_pair:
            self.setWindowTitle("corrkit")
            return
        star = " *" if m.dirty else ""
        self.setWindowTitle(f"corrkit — {m.source.name} ↔ {m.target.name}{star}")

    # ------------------------------------------------------------------------------------------
    # autosave
    # ------------------------------------------------------------------------------------------
    def autosave_file(self) -> Path | None:
        """Where this pair's autosave lives (see :mod:`corrkit_app.autosave`)."""
        if self._session_paths is None:
            return None
        return _autosave.autosave_path(*self._session_paths)

    def _schedule_autosave(self) -> None:
        if self.autosave_enabled and self._session_paths is not None and not self._closing:
            self._autosave_timer.start()

    def session_state(self) -> dict:
        """Landmarks and view state as JSON-able data."""
        m = self.model

        def lms(items: list[Landmark]):
            return [{"source": lm.source, "target": lm.target, "name": lm.name, "uid": lm.uid} for lm in items]

        return {
            "source": str(self._session_paths[0]),
            "target": str(self._session_paths[1]),
            "n_source_file_vertices": m.source.n_file_vertices,
            "n_target_file_vertices": m.target.n_file_vertices,
            "landmarks": lms(m.landmarks),
            "saved_landmarks": lms(m.saved_landmarks),
            "dirty": m.dirty,
            "landmark_path": str(m.landmark_path) if m.landmark_path else None,
            "view": {
                "cameras": [v.camera.relative_state() for v in self.views],
                "linked": self.act_link.isChecked(),
                "wireframe": self.act_wire.isChecked(),
                "shaded": self.act_lit.isChecked(),
                "color_mode": self.color_mode,
                "landmark_mode": self.act_landmark_mode.isChecked(),
            },
        }

    def write_autosave(self) -> None:
        """Write the autosave file now (no-op without a pair or with autosave off)."""
        self._autosave_timer.stop()
        if not self.autosave_enabled or self._session_paths is None or not self.model.has_pair:
            return
        try:
            _autosave.write_autosave(self.autosave_file(), self.session_state())
        except OSError as exc:
            self.messages.append(("warning", f"autosave failed: {exc}"))
            self.status(f"Autosave failed: {exc}")

    def _restore_autosave(self, explicit_landmarks: list[Path] | None) -> None:
        if not self.autosave_enabled:
            return
        path = self.autosave_file()
        data = _autosave.read_autosave(path) if path is not None else None
        if not data:
            return
        m = self.model
        if (data.get("n_source_file_vertices"), data.get("n_target_file_vertices")) != (
            m.source.n_file_vertices,
            m.target.n_file_vertices,
        ):
            self.messages.append(("info", f"autosave {path} belongs to other meshes; ignored"))
            return
        try:
            view = data.get("view", {})
            for cam_state, v in zip(view.get("cameras", []), self.views, strict=False):
                v.camera.set_relative_state(cam_state)
                v.request_render()
            self.act_link.blockSignals(True)
            self.act_link.setChecked(bool(view.get("linked", True)))
            self.act_link.blockSignals(False)
            self.act_wire.setChecked(bool(view.get("wireframe", False)))
            self.act_lit.setChecked(bool(view.get("shaded", True)))
            mode = view.get("color_mode", "correspondence")
            if mode in self.mode_actions and (mode != "error" or (m.gt is not None and m.display_map is not None)):
                self.color_mode = mode
                self.mode_actions[mode].setChecked(True)
            self.act_landmark_mode.setChecked(bool(view.get("landmark_mode", False)))

            def lms(items):
                out = []
                for d in items or []:
                    out.append(Landmark(int(d["source"]), int(d["target"]), str(d["name"]), int(d["uid"])))
                return out

            current, saved = lms(data.get("landmarks")), lms(data.get("saved_landmarks"))
            for lm in current + saved:
                if not (0 <= lm.source < m.source.n_file_vertices and 0 <= lm.target < m.target.n_file_vertices):
                    raise ValueError("landmark index out of range")
            lm_path = Path(data["landmark_path"]) if data.get("landmark_path") else None
            unsaved = bool(data.get("dirty"))
            if explicit_landmarks:
                key_now = [(lm.source, lm.target, lm.name) for lm in m.landmarks]
                key_auto = [(lm.source, lm.target, lm.name) for lm in current]
                if unsaved and key_now != key_auto:
                    answer = self.ask(
                        f"The autosave from {data.get('saved_at', '?')} has {len(current)} unsaved landmarks "
                        f"for this pair. Restore them instead of the {len(m.landmarks)} landmarks from "
                        f"{explicit_landmarks[0].name}?",
                        QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No,
                        QMessageBox.StandardButton.No,
                    )
                    if answer == QMessageBox.StandardButton.Yes:
                        m.restore_landmarks(current, m.saved_landmarks, m.landmark_path)
                return
            m.restore_landmarks(current, saved, lm_path)
            if current:
                what = "unsaved " if unsaved else ""
                self.messages.append(("info", f"restored {len(current)} {what}landmarks from {path}"))
        except (KeyError, TypeError, ValueError) as exc:
            self.messages.append(("warning", f"autosave {path} is damaged ({exc}); ignored"))

    # ------------------------------------------------------------------------------------------
    # screenshots, closing
    # ------------------------------------------------------------------------------------------
    def render_all(self) -> None:
        """Render both views now (instead of waiting for the coalescing timer)."""
        for v in self.views:
            v.render_now()

    def grab_views(self):
        """A QPixmap of both views and the legend as shown (without the reset buttons)."""
        self.render_all()
        for v in self.views:
            v.reset_button.hide()
        try:
            return self.centralWidget().grab()
        finally:
            for v in self.views:
                v.reset_button.show()

    @guarded
    def save_screenshot(self, path) -> bool:
        """Write both views and the legend as a PNG."""
        pm = self.grab_views()
        if not pm.save(str(path)):
            raise CorrkitError("cannot write the screenshot", path=path, fix="Check the folder exists and is writable.")
        self.status(f"Screenshot saved to {path}.")
        return True

    @guarded
    def ask_screenshot(self) -> None:
        """File > Save screenshot."""
        p, _ = QFileDialog.getSaveFileName(
            self, "Save screenshot", str(Path(self._start_dir() or ".") / "corrkit.png"), "PNG (*.png)"
        )
        if p:
            self.save_screenshot(p)

    def closeEvent(self, event) -> None:  # noqa: N802
        if self.model.dirty and self.interactive:
            answer = QMessageBox.question(
                self,
                "corrkit",
                f"{len(self.model.landmarks)} landmarks have unsaved changes. Save them before closing?",
                QMessageBox.StandardButton.Save
                | QMessageBox.StandardButton.Discard
                | QMessageBox.StandardButton.Cancel,
                QMessageBox.StandardButton.Save,
            )
            if answer == QMessageBox.StandardButton.Cancel:
                event.ignore()
                return
            if answer == QMessageBox.StandardButton.Save:
                if not self.save_landmarks_default():
                    event.ignore()
                    return
            elif answer == QMessageBox.StandardButton.Discard:
                # Discarding is deliberate: the next start restores the last saved landmarks.
                m = self.model
                m.restore_landmarks(list(m.saved_landmarks), list(m.saved_landmarks), m.landmark_path)
        self._closing = True
        self.write_autosave()
        self.runner.cancel_all()
        self.workbench.shutdown()
        for v in self.views:
            v.release()
        event.accept()


_PYMESHLAB_READY = False


def _warm_up_pymeshlab() -> None:
    """Initialise pymeshlab on the GUI thread before any worker thread loads a mesh.

    Measured here: when pymeshlab's first use happens on a worker thread while Open3D's EGL
    contexts exist, the process aborts at exit inside Mesa ("malloc_consolidate(): unaligned
    fastbin chunk detected"); one ``MeshSet()`` on the main thread first avoids it.
    """
    global _PYMESHLAB_READY
    if not _PYMESHLAB_READY:
        import pymeshlab

        pymeshlab.MeshSet()
        _PYMESHLAB_READY = True


def _home_rotation(vertices: np.ndarray) -> np.ndarray:
    """World-to-camera rotation looking along the shape's thinnest principal axis, world up kept up."""
    from .colors import principal_frame

    _, axes, _ = principal_frame(vertices)
    f = axes[2].copy()
    for ref in (np.array([0, 0, -1.0]), np.array([0, -1.0, 0]), np.array([-1.0, 0, 0])):
        if abs(f @ ref) > 0.3:
            if f @ ref < 0:
                f = -f
            break
    up = None
    for ref in (np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), axes[0]):
        u = ref - (ref @ f) * f
        if np.linalg.norm(u) > 0.3:
            up = u / np.linalg.norm(u)
            break
    y = -up
    x = np.cross(y, f)
    return np.stack([x, y, f])


def _order_vts(paths, model) -> list[Path]:
    """Order two .vts files as (source, target) by matching their names to the meshes'."""
    paths = [Path(p) for p in paths]
    if len(paths) != 2 or not model.has_pair:
        return paths
    t_stem = model.target.name
    s_stem = model.source.name
    if paths[0].stem == t_stem or (paths[1].stem == s_stem and paths[0].stem != s_stem):
        return [paths[1], paths[0]]
    return paths


def _load_pair(req: LoadRequest, ctx) -> LoadResult:
    """The load task (runs on a worker thread)."""
    from corrkit.shape import Shape

    ctx.report(f"Loading {req.source.name}…", 0.05)
    source = Shape.load(req.source)
    ctx.report(f"Loading {req.target.name}…", 0.4)
    target = Shape.load(req.target)
    p2p = gt = lms = None
    if req.map is not None:
        ctx.report(f"Reading map {req.map.name}…", 0.7)
        p2p = read_map(req.map, source, target)
    if req.gt:
        ctx.report("Reading ground truth…", 0.75)
        gt = read_ground_truth(req.gt, source, target)
    if req.landmarks:
        ctx.report("Reading landmarks…", 0.8)
        lms = read_landmark_files(req.landmarks, source, target)
    ctx.report("Preparing views…", 0.9)
    colors = _colors.position_colors(source.vertices)
    source.mean_edge_length  # noqa: B018 - warm the cache off the UI thread
    return LoadResult(req, source, target, p2p, gt, lms, colors, ctx.warnings)


def environment_ok() -> str | None:
    """None if Qt can start here, else the reason (used by the command line)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        if os.environ.get("QT_QPA_PLATFORM", "") not in ("offscreen", "minimal", "vnc", "eglfs", "linuxfb"):
            return "no display"
    return None
