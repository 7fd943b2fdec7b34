"""A non-modal message strip above the views: notes about a load or a restore, dismissed with a click.

Messages that need no answer (a mesh's non-manifold edges, what an autosave restored) go here
instead of a modal dialog per message: the user can keep working and read them when ready. One
:meth:`Banner.show_messages` call replaces what the banner showed (one banner per load).
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QFrame, QHBoxLayout, QLabel, QSizePolicy, QToolButton, QWidget

STYLES = {
    "warning": "QFrame#banner { background: #fff3cd; border: 1px solid #e0c060; }",
    "info": "QFrame#banner { background: #e7f1fb; border: 1px solid #9cc2e8; }",
}
#: Lines shown at once (the rest are in the tooltip).
MAX_LINES = 4


class Banner(QFrame):
    """A dismissable strip with a title and a few lines of text (hidden until there is something to say)."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setObjectName("banner")
        self.level = ""
        self.lines: list[str] = []
        lay = QHBoxLayout(self)
        lay.setContentsMargins(8, 4, 4, 4)
        self.label = QLabel(self)
        self.label.setWordWrap(True)
        self.label.setTextFormat(Qt.TextFormat.PlainText)
        self.label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.label.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        self.close_button = QToolButton(self)
        self.close_button.setText("Dismiss")
        self.close_button.setAutoRaise(True)
        self.close_button.setToolTip("Hide this message")
        self.close_button.clicked.connect(self.dismiss)
        lay.addWidget(self.label, 1)
        lay.addWidget(self.close_button, 0, Qt.AlignmentFlag.AlignTop)
        self.hide()

    def show_messages(self, level: str, title: str, lines: list[str]) -> None:
        """Show ``title`` and ``lines`` (``level``: ``"warning"`` or ``"info"``), replacing what was shown."""
        self.level, self.lines = level, list(lines)
        self.setStyleSheet(STYLES.get(level, STYLES["info"]))
        shown = self.lines[:MAX_LINES]
        more = len(self.lines) - len(shown)
        text = title + "".join(f"\n• {line}" for line in shown)
        if more > 0:
            text += f"\n… and {more} more (hover to read them all)"
        self.label.setText(text)
        self.setToolTip("\n".join([title, *self.lines]))
        self.show()

    @property
    def text(self) -> str:
        """What the banner says now ("" when hidden)."""
        return self.label.text() if self.isVisible() else ""

    def dismiss(self) -> None:
        """Hide the banner."""
        self.hide()
