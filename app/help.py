"""Help > Controls: every mouse gesture and key of the window, generated so that it cannot go stale.

The keys come from the action table (:meth:`~.actions.ActionSet.shortcut_rows`, so a new action
with a shortcut appears here by itself) plus the few keys handled outside actions
(:data:`corrkit_app.main_window.KEY_CONTROLS`); the mouse from the views' own bindings
(:data:`corrkit_app.view_mouse.MOUSE_CONTROLS`). The dialog is not modal: it can stay open beside the views.
"""

from __future__ import annotations

from html import escape

from PySide6.QtWidgets import QDialog, QMessageBox, QTextBrowser, QVBoxLayout


def controls_html(mouse: tuple[tuple[str, str], ...], keys: list[tuple[str, str, str]]) -> str:
    """An HTML page with a table of mouse gestures and one of keys ``(entry, key, tip)``."""
    rows = "".join(f"<tr><td><b>{escape(g)}</b></td><td>{escape(e)}</td></tr>" for g, e in mouse)
    key_rows = "".join(
        f"<tr><td><b>{escape(k)}</b></td><td>{escape(entry)}</td><td style='color:#555'>{escape(tip)}</td></tr>"
        for entry, k, tip in keys
    )
    return (
        "<h3>Mouse (in either 3D view)</h3>"
        f"<table cellspacing='4'>{rows}</table>"
        "<h3>Keys</h3>"
        f"<table cellspacing='4'>{key_rows}</table>"
        "<p style='color:#555'>Vertex indices shown and written are 0-based, in each mesh file's own vertex order.</p>"
    )


class Help:
    """The Help menu's commands for one window."""

    def __init__(self, window):
        self.window = window
        self.dialog: QDialog | None = None

    def key_rows(self) -> list[tuple[str, str, str]]:
        """``(what, key, tip)`` for every key of the window: the actions' shortcuts, then the other keys."""
        from .main_window import KEY_CONTROLS

        return [*self.window.actions.shortcut_rows(), *KEY_CONTROLS]

    def html(self) -> str:
        """The Controls page."""
        from .view_mouse import MOUSE_CONTROLS

        return controls_html(MOUSE_CONTROLS, self.key_rows())

    def show_controls(self) -> QDialog:
        """Help > Controls: a non-modal window listing the mouse and keyboard controls."""
        if self.dialog is None:
            self.dialog = QDialog(self.window)
            self.dialog.setWindowTitle("corrkit — controls")
            self.dialog.setModal(False)
            lay = QVBoxLayout(self.dialog)
            self.browser = QTextBrowser(self.dialog)
            lay.addWidget(self.browser)
            self.dialog.resize(620, 560)
        self.browser.setHtml(self.html())
        self.dialog.show()
        self.dialog.raise_()
        return self.dialog

    def show_about(self) -> None:
        """Help > About."""
        import corrkit

        text = (f"corrkit {corrkit.__version__}: dense correspondences between deformable 3D shapes "
                "(incremental functional maps with multiscale spectral manifold wavelets).")
        if self.window.interactive:
            QMessageBox.about(self.window, "About corrkit", text)
        else:
            self.window.dialogs.note("info", text)
