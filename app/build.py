"""``build_app()``: the one place where the model, the window, the workbench and the menus are put together.

Order matters and lives here only: the plain-Python :class:`~.app_model.AppModel` (with a Qt
dispatcher) first, pymeshlab initialised on the GUI thread, then the window and its views, the
workbench (pipeline dock, live plot), and last the actions, menus and toolbar from the one table in
:mod:`.actions`, whose handlers are the window's, its views', its file commands' and the workbench's methods.
"""

from __future__ import annotations

from .loading import DEFAULT_EIGEN_K


def build_app(
    interactive: bool = True,
    eigen_k: int = DEFAULT_EIGEN_K,
    autosave: bool = True,
    auto_rematch: bool = True,
):
    """A ready :class:`~.main_window.MainWindow` (not shown) with its workbench and menus.

    ``interactive=False`` (screenshots, scripts) sends messages to stderr instead of dialogs;
    ``eigen_k`` eigenpairs per shape are precomputed after loading (0: none); ``autosave`` restores
    and writes the per-pair autosave; ``auto_rematch`` re-runs the pipeline after each landmark
    edit (the Pipeline menu's toggle). The views render at their own size.
    """
    from . import gc_pin
    from .actions import ActionSet
    from .app_model import AppModel
    from .correction_ui import CorrectionUI
    from .help import Help
    from .loading import warm_up_pymeshlab
    from .main_window import MainWindow
    from .qt_bridge import QtDispatcher
    from .workbench import Workbench

    gc_pin.install()  # collections on the GUI thread only: workers must never destroy Qt objects
    dispatcher = QtDispatcher()
    app = AppModel(dispatcher, eigen_k=eigen_k, auto_rematch=auto_rematch)
    warm_up_pymeshlab()
    window = MainWindow(app, interactive=interactive, autosave=autosave)
    dispatcher.setParent(window)
    workbench = Workbench(window, app)
    window.workbench = workbench
    window.help = Help(window)
    window.correction_ui = CorrectionUI(window, app, workbench)
    actions = ActionSet(window, {"window": window, "views": window.view_pair, "files": window.files,
                                 "workbench": workbench, "help": window.help, "correction": window.correction_ui},
                        app.session.undo_stack)
    window.attach_actions(actions)
    workbench.attach_actions(actions)
    window.correction_ui.attach_actions(actions)
    return window
