"""Every menu entry, toolbar button and shortcut of the window, declared in one table.

:data:`ACTIONS` lists them in menu order. Each :class:`ActionSpec` names its menu, the handler (a
method of the window or of the workbench, as ``"files.ask_open_pair"``), its shortcut, tip,
whether it is checkable, its place on the toolbar and what it needs to be enabled. Colour modes
come from :data:`corrkit_app.coloring.MODES` and exporters from the plugin registry, so they are
added to the table by :func:`action_table`. :class:`ActionSet` makes the QActions, menus and the
toolbar, and lists the shortcuts for a help page.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import QMainWindow

from .coloring import MODES
from .qt_bridge import undo_actions

MENUS = ("File", "Edit", "View", "Pipeline", "Export", "Help")
MENU_TEXT = {"File": "&File", "Edit": "&Edit", "View": "&View", "Pipeline": "&Pipeline", "Export": "E&xport",
             "Help": "&Help"}


@dataclass(frozen=True)
class ActionSpec:
    """One action: where it appears, what it calls, and how to reach it.

    ``handler`` is ``"window.method"``, ``"files.method"`` (:class:`~.file_commands.FileCommands`),
    ``"help.method"`` (:class:`~.help.Help`) or ``"workbench.method"`` (checkable actions pass the new
    state, actions with ``arg`` pass it); ``"correction.method"`` is :class:`~.correction_ui.CorrectionUI`.
    ``short`` is the toolbar button's text. ``shortcut`` is a key text ("Ctrl+M") or the name of a
    ``QKeySequence.StandardKey`` ("Open"). ``toolbar`` orders the toolbar buttons (0: not on it;
    the integer part groups them between separators). ``group`` makes checkable actions exclusive.
    ``needs`` is ``"pair"`` (shapes loaded) or ``"map"`` (a current map) for enabling; ``""`` means
    the owner enables it. ``separator`` puts a line above the entry in its menu.
    """

    id: str
    text: str
    menu: str
    handler: str = ""
    shortcut: str = ""
    tip: str = ""
    checkable: bool = False
    checked: bool = False
    toolbar: float = 0
    group: str = ""
    needs: str = ""
    separator: bool = False
    arg: object = None
    short: str = ""  # the toolbar button's text, when shorter than the menu entry's


A = ActionSpec
BASE_ACTIONS = (
    A("open", "&Open pair…", "File", "files.ask_open_pair", "Open", "Open a source and a target mesh", toolbar=1),
    A("sample", "Open &sample pair", "File", "files.open_sample"),
    A("open_session", "Open sess&ion…", "File", "workbench.ask_open_session", tip="Restore a saved session",
      separator=True),
    A("map", "Load &map…", "File", "files.ask_load_map", "Ctrl+M", "A pointwise map: one line per target vertex",
      needs="pair", separator=True),
    A("gt", "Load &ground truth…", "File", "files.ask_load_gt", "Ctrl+G",
      "A map file, or two .vts files (source, target)", needs="pair"),
    A("lm_load", "Load &landmarks…", "File", "files.ask_load_landmarks", "Ctrl+L",
      "A pair .txt file, or two MeshLab .pp files", needs="pair", separator=True),
    A("lm_save", "&Save landmarks", "File", "files.save_landmarks_default", "Save", needs="pair"),
    A("lm_save_as", "Save landmarks &as…", "File", "files.ask_save_landmarks", "SaveAs", needs="pair"),
    A("lm_save_pp", "Export landmarks as MeshLab .pp…", "File", "files.ask_save_landmarks_pp", needs="pair"),
    A("screenshot", "Save s&creenshot…", "File", "files.ask_screenshot", needs="pair", separator=True),
    A("quit", "&Quit", "File", "window.close", "Quit", separator=True),
    A("undo", "&Undo", "Edit", toolbar=2.1),
    A("redo", "&Redo", "Edit", toolbar=2.2),
    A("landmark_mode", "&Landmark mode", "Edit", "window.set_landmark_mode", "L",
      "Click a source vertex, then its match on the target, to add a landmark pair", checkable=True,
      toolbar=2.0, needs="pair", separator=True),
    A("delete", "&Delete landmark", "Edit", "window.delete_selected_landmark", "Delete"),
    A("suggest", "Su&ggest landmark", "Edit", "correction.suggest_landmark", "S",
      "Show where one more landmark pair would help the map most; then click its match on the source "
      "(again: the next suggestion)", toolbar=2.3, short="Suggest", separator=True),
    A("link", "Lin&k cameras", "View", "views.set_linked", "K", "Turning one view turns the other",
      checkable=True, checked=True, toolbar=3.0, short="Link"),
    A("wire", "&Wireframe", "View", "views.set_wireframe", "W", checkable=True, toolbar=3.1),
    A("lit", "S&haded", "View", "views.set_lit", "H", checkable=True, checked=True),
    A("points_larger", "&Larger points", "View", "views.scale_points", "]", "Point clouds: draw the points larger",
      arg=1.25),
    A("points_smaller", "S&maller points", "View", "views.scale_points", "[", "Point clouds: draw the points smaller",
      arg=0.8),
    A("reset", "&Reset views", "View", "views.reset", "R", toolbar=3.2, short="Reset"),
    A("plot", "Live &plot", "View", "workbench.set_plot_visible", "P",
      "Show the live plot beside the views (hide it to give a narrow window's views its width)",
      checkable=True, checked=True),
    A("run", "&Run", "Pipeline", "workbench.run", "F5",
      "Initial map, then refine to the end; continues a paused or stepped run"),
    A("step", "&Step", "Pipeline", "workbench.step", "F6", "One step (the initial map first)"),
    A("pause", "&Pause", "Pipeline", "workbench.pause"),
    A("resume", "Res&ume", "Pipeline", "workbench.resume"),
    A("cancel_run", "&Cancel run", "Pipeline", "workbench.cancel"),
    A("reset_run", "Rese&t run", "Pipeline", "workbench.reset"),
    A("auto_rematch", "Re-match after &edits", "Pipeline", "correction.set_auto",
      tip="Adding, moving or deleting a landmark re-runs the pipeline: IFM* first, then the full method",
      checkable=True, checked=True, separator=True),
    A("rematch_now", "Re-&match now", "Pipeline", "correction.rematch_now", "Ctrl+R",
      "The whole pipeline for the current landmarks, off the UI thread", needs="pair"),
    A("save_preset", "Save &preset…", "Pipeline", "workbench.ask_save_preset", separator=True),
    A("load_preset", "&Load preset…", "Pipeline", "workbench.ask_load_preset"),
    A("export_all", "&Everything…", "Export", "workbench.ask_export_all", "Ctrl+E",
      "Maps, C, coloured PLY meshes, landmarks, metrics and plots, session", needs="map"),
)
TAIL_ACTIONS = (
    A("export_confidence", "&Confidence…", "Export", "correction.ask_export_confidence",
      tip="The map's confidence per target vertex in [0, 1] (1: reliable), in file order, as 'corrkit match "
      "--confidence' writes it", needs="map"),
    A("one_based", "&1-based indices in text maps", "Export", "workbench.set_one_based",
      tip="Text map files list 1-based vertex indices (the header says so)", checkable=True, separator=True),
    A("save_session", "Save &session…", "Export", "workbench.ask_save_session",
      tip="A JSON file that restores all this", needs="map", separator=True),
    A("copy_command", "&Copy as command", "Export", "workbench.copy_command", "Ctrl+Shift+C",
      "Put the equivalent 'corrkit match …' line on the clipboard", needs="pair"),
    A("help_controls", "&Controls…", "Help", "help.show_controls", "F1", "Every mouse gesture and key"),
    A("about", "&About corrkit", "Help", "help.show_about"),
)


def action_table() -> tuple[ActionSpec, ...]:
    """The whole table: the fixed actions, a colour-mode entry per mode and an export entry per exporter."""
    from corrkit.registry import registry

    modes = tuple(
        A(f"mode_{m.key}", m.text, "View", "window.set_color_mode", checkable=True, checked=m.key == MODES[0].key,
          toolbar=4 + k / 10, group="color_mode", separator=k == 0, arg=m.key,
          short=m.text.replace("&", "").replace(" colours", ""))
        for k, m in enumerate(MODES)
    )
    exporters = tuple(
        A(f"export_{spec.name}", f"{spec.title}…", "Export", "workbench.ask_export", tip=spec.description,
          needs="map", separator=k == 0, arg=[spec.name])
        for k, spec in enumerate(registry().of_kind("exporter"))
    )
    head = [a for a in BASE_ACTIONS if a.menu != "Export"]
    return (*head, *modes, *[a for a in BASE_ACTIONS if a.menu == "Export"], *exporters, *TAIL_ACTIONS)


def _key(shortcut: str) -> QKeySequence:
    standard = getattr(QKeySequence.StandardKey, shortcut, None)
    return QKeySequence(standard) if standard is not None else QKeySequence(shortcut)


def _resolve(handler: str, targets: dict[str, object]) -> Callable:
    owner, _, name = handler.partition(".")
    return getattr(targets[owner], name)


class ActionSet:
    """The QActions, menus and toolbar built from the table; ``actions["run"]`` is one action."""

    def __init__(self, window: QMainWindow, targets: dict[str, object], stack, table=None):
        """Build everything: ``targets`` maps handler owners (``"window"``, ``"workbench"``) to
        objects; ``stack`` is the session's command stack (Undo and Redo follow it)."""
        self.specs = action_table() if table is None else tuple(table)
        self.actions: dict[str, QAction] = {}
        groups: dict[str, QActionGroup] = {}
        undo, redo = undo_actions(stack, window)
        for spec in self.specs:
            if spec.id == "undo":
                a = undo
            elif spec.id == "redo":
                a = redo
            else:
                a = QAction(spec.text, window)
                if spec.short:
                    a.setIconText(spec.short)
                if spec.shortcut:
                    a.setShortcut(_key(spec.shortcut))
                a.setCheckable(spec.checkable)
                a.setChecked(spec.checked)
                if spec.tip:
                    a.setStatusTip(spec.tip)
                    a.setToolTip(spec.tip)
                if spec.group:
                    groups.setdefault(spec.group, QActionGroup(window)).addAction(a)
                _connect(a, spec, targets)
            self.actions[spec.id] = a
        bar = window.menuBar()
        self.menus = {name: bar.addMenu(MENU_TEXT[name]) for name in MENUS}
        for spec in self.specs:
            menu = self.menus[spec.menu]
            if spec.separator and not menu.isEmpty():
                menu.addSeparator()
            menu.addAction(self.actions[spec.id])
        self.toolbar = window.addToolBar("Main")
        self.toolbar.setObjectName("main_toolbar")
        previous = None
        for spec in sorted((s for s in self.specs if s.toolbar), key=lambda s: s.toolbar):
            if previous is not None and int(spec.toolbar) != int(previous):
                self.toolbar.addSeparator()
            self.toolbar.addAction(self.actions[spec.id])
            previous = spec.toolbar

    def __getitem__(self, action_id: str) -> QAction:
        return self.actions[action_id]

    def update_enabled(self, has_pair: bool, has_map: bool) -> None:
        """Enable the actions whose ``needs`` is ``"pair"`` or ``"map"`` from the session's state."""
        for spec in self.specs:
            if spec.needs == "pair":
                self.actions[spec.id].setEnabled(has_pair)
            elif spec.needs == "map":
                self.actions[spec.id].setEnabled(has_pair and has_map)

    def shortcut_rows(self) -> list[tuple[str, str, str]]:
        """``(menu entry, shortcut, tip)`` for every action with a shortcut (for a help page)."""
        return [(spec.text.replace("&", "").rstrip("…"), a.shortcut().toString(), spec.tip)
                for spec in self.specs if not (a := self.actions[spec.id]).shortcut().isEmpty()]


def _connect(action: QAction, spec: ActionSpec, targets: dict[str, object]) -> None:
    if not spec.handler:
        return
    fn = _resolve(spec.handler, targets)
    if spec.arg is not None:
        arg = spec.arg
        action.triggered.connect(lambda _checked=False: fn(arg))
    elif spec.checkable:
        action.toggled.connect(fn)
    else:
        action.triggered.connect(lambda _checked=False: fn())
