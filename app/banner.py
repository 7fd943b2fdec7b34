"""A non-modal message strip above the views: notes about a load or a restore, dismissed with a click.

Messages that need no answer (a mesh's non-manifold edges, what an autosave restored) go here
instead of a modal dialog per message: the user can keep working and read them when ready. One
:meth:`Banner.show_messages` call replaces what the banner showed (one banner per load).

The banner never takes much of the window: notes that say the same of several files are merged
into one (:func:`merge_equal_notes`), and the text is shown in a scroll area at most
:data:`COLLAPSED_LINES` lines tall; **Show all** lifts the cap to :data:`EXPANDED_LINES` (still
scrolling beyond), so every note stays reachable, and **Dismiss** hides them all.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QFrame, QHBoxLayout, QLabel, QScrollArea, QSizePolicy, QToolButton, QVBoxLayout, QWidget

STYLES = {
    "warning": "QFrame#banner { background: #fff3cd; border: 1px solid #e0c060; }",
    "info": "QFrame#banner { background: #e7f1fb; border: 1px solid #9cc2e8; }",
}
#: Text lines shown at once while collapsed (about a tenth of a 650 px window); the rest scroll.
COLLAPSED_LINES = 4
#: Text lines shown at once after Show all (the rest scroll).
EXPANDED_LINES = 14


def merge_equal_notes(lines: list[str]) -> list[str]:
    """``lines`` with the notes that say the same of several files merged, in first-seen order.

    A note ``"NAME: text"`` whose ``text`` another note also has becomes one ``"NAME1, NAME2: text"``
    (the meshio warnings start with the file's name); identical lines are kept once."""
    order: list[str] = []
    names: dict[str, list[str]] = {}
    for line in lines:
        name, sep, body = line.partition(": ")
        key, who = (body, name) if sep and name and body else (line, "")
        if key not in names:
            order.append(key)
            names[key] = []
        if who and who not in names[key]:
            names[key].append(who)
    return [f"{', '.join(names[key])}: {key}" if names[key] else key for key in order]


class Banner(QFrame):
    """A dismissable strip with a title and notes (hidden until there is something to say)."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setObjectName("banner")
        self.level = ""
        self.lines: list[str] = []
        self.expanded = False
        lay = QHBoxLayout(self)
        lay.setContentsMargins(8, 4, 4, 4)
        self.label = QLabel()
        self.label.setWordWrap(True)
        self.label.setTextFormat(Qt.TextFormat.PlainText)
        self.label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.label.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop)
        self.scroll = QScrollArea(self)
        self.scroll.setWidget(self.label)
        self.scroll.setWidgetResizable(True)
        self.scroll.setFrameShape(QFrame.Shape.NoFrame)
        # a word wider than the banner (a long path: a label cannot wrap it) scrolls sideways, else cut off
        self.scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAsNeeded)
        self.scroll.setStyleSheet("QScrollArea, QScrollArea > QWidget > QWidget { background: transparent; }")
        self.scroll.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        buttons = QVBoxLayout()
        buttons.setSpacing(0)
        self.close_button = self._button("Dismiss", "Hide these notes", self.dismiss)
        self.more_button = self._button("Show all", "Show every note (the banner grows; it scrolls beyond "
                                        f"{EXPANDED_LINES} lines)", self.toggle_expanded)
        buttons.addWidget(self.close_button)
        buttons.addWidget(self.more_button)
        buttons.addStretch(1)
        lay.addWidget(self.scroll, 1)
        lay.addLayout(buttons, 0)
        self.hide()

    def _button(self, text: str, tip: str, slot) -> QToolButton:
        b = QToolButton(self)
        b.setText(text)
        b.setAutoRaise(True)
        b.setToolTip(tip)
        b.clicked.connect(slot)
        return b

    def show_messages(self, level: str, title: str, lines: list[str]) -> None:
        """Show ``title`` and ``lines`` (``level``: ``"warning"`` or ``"info"``), replacing what was shown;
        equal notes of several files are merged (:func:`merge_equal_notes`)."""
        self.level, self.lines = level, merge_equal_notes(list(lines))
        self.expanded = False
        self.setStyleSheet(STYLES.get(level, STYLES["info"]))
        self.label.setText(title + "".join(f"\n• {line}" for line in self.lines))
        self.show()
        self._fit_height()

    @property
    def text(self) -> str:
        """What the banner says now, every note ("" when hidden)."""
        return self.label.text() if self.isVisible() else ""

    def toggle_expanded(self) -> None:
        """Show every note (up to :data:`EXPANDED_LINES` lines, scrolling beyond), or collapse again."""
        self.expanded = not self.expanded
        self._fit_height()

    def dismiss(self) -> None:
        """Hide the banner."""
        self.hide()

    def _fit_height(self) -> None:
        # the scroll area as tall as the text, capped (collapsed or expanded); Show all only when it helps
        spacing = self.fontMetrics().lineSpacing()
        needed = self.label.heightForWidth(max(self.scroll.viewport().width(), 50))
        cap = (EXPANDED_LINES if self.expanded else COLLAPSED_LINES) * spacing + 1  # whole lines, no sliver
        too_wide = self.label.minimumSizeHint().width() > self.scroll.viewport().width()
        bar = self.scroll.horizontalScrollBar().sizeHint().height() if too_wide else 0  # (under the lines)
        self.scroll.setFixedHeight(max(min(needed + 1, cap), spacing + 1) + bar)
        self.more_button.setVisible(self.expanded or needed > COLLAPSED_LINES * spacing)
        self.more_button.setText("Show less" if self.expanded else "Show all")

    def resizeEvent(self, event) -> None:  # noqa: N802
        super().resizeEvent(event)
        if event.size().width() != event.oldSize().width():
            self._fit_height()
