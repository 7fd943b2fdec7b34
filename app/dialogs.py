"""Dialogs and messages: file choosers, message boxes, and the guard that turns errors into dialogs.

:class:`Dialogs` is the only place the app opens a ``QMessageBox`` or a ``QFileDialog``. A window
made with ``interactive=False`` (screenshots, scripts) writes messages to stderr instead and takes
each question's default answer. Every message is also kept in :attr:`Dialogs.messages` as
``(level, text)``.
"""

from __future__ import annotations

import functools
import sys
import traceback

from PySide6.QtWidgets import QFileDialog, QMessageBox, QWidget

from corrkit.errors import CorrkitError
from corrkit.meshio import SHAPE_EXTENSIONS

MESH_FILTER = f"Meshes and point clouds ({' '.join('*' + e for e in SHAPE_EXTENSIONS)});;All files (*)"


def error_text(exc: BaseException) -> tuple[str, str]:
    """``(message, traceback)`` for an exception: a user error's own words, or "Unexpected error" and details.

    An error raised inside an event callback arrives wrapped by psygnal; the original is reported.
    """
    cause = exc
    while cause.__cause__ is not None and type(cause).__name__ == "EmitLoopError":
        cause = cause.__cause__
    if isinstance(cause, CorrkitError):
        return str(cause), ""
    return f"Unexpected error: {type(cause).__name__}: {cause}", traceback.format_exc()


def guarded(method):
    """Run a UI action so that no exception escapes: user errors and bugs become dialogs.

    The decorated method's object must have a ``show_error(text, details)`` method.
    """

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the app must survive its own bugs
            self.show_error(*error_text(exc))
        return None

    return wrapper


class Dialogs:
    """Message boxes and file choosers of one window."""

    Yes = QMessageBox.StandardButton.Yes
    No = QMessageBox.StandardButton.No
    Save = QMessageBox.StandardButton.Save
    Discard = QMessageBox.StandardButton.Discard
    Cancel = QMessageBox.StandardButton.Cancel

    def __init__(self, parent: QWidget, interactive: bool = True):
        self.parent = parent
        self.interactive = interactive
        self.messages: list[tuple[str, str]] = []

    # --- messages -----------------------------------------------------------------------------------
    def error(self, text: str, details: str = "") -> None:
        """An error dialog (stderr when not interactive)."""
        self.messages.append(("error", text))
        if details:
            print(details, file=sys.stderr)
        if self.interactive:
            QMessageBox.critical(self.parent, "corrkit", text)
        else:
            print(f"corrkit-app: error: {text}", file=sys.stderr)

    def warning(self, text: str) -> None:
        """A warning dialog (stderr when not interactive)."""
        self.messages.append(("warning", text))
        if self.interactive:
            QMessageBox.warning(self.parent, "corrkit", text)
        else:
            print(f"corrkit-app: warning: {text}", file=sys.stderr)

    def note(self, level: str, text: str) -> None:
        """Keep a message without showing a dialog."""
        self.messages.append((level, text))

    def ask(self, text: str, buttons, default):
        """A question with ``buttons``; non-interactive windows take ``default``."""
        if not self.interactive:
            return default
        return QMessageBox.question(self.parent, "corrkit", text, buttons, default)

    def yes_no(self, text: str, default_yes: bool = False) -> bool:
        """A yes/no question."""
        default = self.Yes if default_yes else self.No
        return self.ask(text, self.Yes | self.No, default) == self.Yes

    def save_discard_cancel(self, text: str) -> str:
        """``"save"``, ``"discard"`` or ``"cancel"`` (default: save)."""
        answer = self.ask(text, self.Save | self.Discard | self.Cancel, self.Save)
        return {self.Save: "save", self.Discard: "discard"}.get(answer, "cancel")

    # --- files --------------------------------------------------------------------------------------
    def open_file(self, title: str, start: str = "", filters: str = "All files (*)") -> str:
        """One existing file ("" when cancelled)."""
        path, _ = QFileDialog.getOpenFileName(self.parent, title, start, filters)
        return path

    def open_files(self, title: str, start: str = "", filters: str = "All files (*)") -> list[str]:
        """Several existing files (empty when cancelled)."""
        paths, _ = QFileDialog.getOpenFileNames(self.parent, title, start, filters)
        return list(paths)

    def save_file(self, title: str, default: str = "", filters: str = "All files (*)") -> str:
        """A file name to write ("" when cancelled)."""
        path, _ = QFileDialog.getSaveFileName(self.parent, title, default, filters)
        return path

    def folder(self, title: str, start: str = "") -> str:
        """A folder ("" when cancelled)."""
        return QFileDialog.getExistingDirectory(self.parent, title, start)
