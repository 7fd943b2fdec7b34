"""The thin Qt adapter of the plain-Python model: the GUI thread's dispatcher and undo/redo actions.

The model never imports Qt. Qt is needed at two seams only:

- results computed on worker threads must run on the GUI thread: :class:`QtDispatcher` is the
  model's dispatcher (see :mod:`.dispatch`), a queued signal into the Qt event loop;
- the Edit menu's Undo and Redo follow the model's :class:`~.commands.CommandStack`:
  :func:`undo_actions` makes the two QActions and keeps their text and enabled state in step.

Everything else (views, panels) connects to the model's psygnal events directly; those fire on the
GUI thread because every worker result arrives through the dispatcher.
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QObject, Qt, Signal
from PySide6.QtGui import QAction, QKeySequence

from .commands import CommandStack


class QtDispatcher(QObject):
    """Runs posted callables on the thread this object lives on (the GUI thread)."""

    _posted = Signal(object)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._posted.connect(self._run, Qt.ConnectionType.QueuedConnection)

    def post(self, fn: Callable[[], object]) -> None:
        """Queue ``fn`` for the GUI thread (safe from any thread).

        After the window (this object's parent) is gone, nothing is left to deliver to: a worker
        that finishes late drops its result instead of raising in its thread.
        """
        try:
            self._posted.emit(fn)
        except RuntimeError:  # "Signal source has been deleted": the window was closed meanwhile
            pass

    def _run(self, fn: Callable[[], object]) -> None:
        # a bound method: the queued call is delivered to this object's (the GUI) thread
        fn()


def undo_actions(stack: CommandStack, parent: QObject) -> tuple[QAction, QAction]:
    """Undo and Redo actions bound to ``stack`` (text names the command, disabled when there is none)."""
    undo = QAction("&Undo", parent)
    redo = QAction("&Redo", parent)
    undo.setIconText("Undo")  # the toolbar button keeps a short label; the menu entry names the command
    redo.setIconText("Redo")
    undo.setShortcut(QKeySequence(QKeySequence.StandardKey.Undo))
    redo.setShortcut(QKeySequence(QKeySequence.StandardKey.Redo))
    undo.triggered.connect(stack.undo)
    redo.triggered.connect(stack.redo)

    def sync() -> None:
        undo.setEnabled(stack.can_undo())
        redo.setEnabled(stack.can_redo())
        undo.setText(f"&Undo {stack.undo_text()}" if stack.can_undo() else "&Undo")
        redo.setText(f"&Redo {stack.redo_text()}" if stack.can_redo() else "&Redo")

    stack.changed.connect(sync)
    undo.destroyed.connect(lambda *_: stack.changed.disconnect(sync))
    sync()
    return undo, redo
