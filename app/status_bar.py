"""The window's status bar: a message on the left, the last run's result, progress with Cancel.

Messages come and go (a pick, a load, a hint); the last run's result line stays in its own
permanent label until the next result, so a glance at the status bar always tells how the shown
map was made and how good it is.
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QProgressBar, QPushButton, QStatusBar


class StatusBar:
    """The widgets of one window's status bar; ``cancel`` is called by the Cancel button."""

    def __init__(self, bar: QStatusBar, cancel: Callable[[], None]):
        self.label = QLabel("Open a pair of meshes (File > Open pair, or drop two files here).")
        bar.addWidget(self.label, 1)
        self.result_label = QLabel("")
        self.result_label.setMaximumWidth(460)
        self.result_label.setStyleSheet("QLabel { color: #234; padding: 0 6px; border-left: 1px solid #ccc; }")
        self.result_label.hide()
        bar.addPermanentWidget(self.result_label)
        self.progress = QProgressBar()
        self.progress.setMaximumWidth(220)
        self.progress.setFormat("%p%")  # the message on the left says what runs (a narrow bar cannot)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.clicked.connect(cancel)
        bar.addPermanentWidget(self.progress)
        bar.addPermanentWidget(self.cancel_button)
        self.progress.hide()
        self.cancel_button.hide()

    def message(self, text: str) -> None:
        """Replace the message on the left (its tooltip holds the whole text when a narrow bar cuts it)."""
        self.label.setText(text)
        self.label.setToolTip(text)

    def result(self, text: str) -> None:
        """Keep ``text`` (a run's result line) until the next result ("" hides it)."""
        bar = self.result_label.parentWidget()
        # at most 40% of the bar, so the message on the left keeps room in a narrow window
        self.result_label.setMaximumWidth(int(min(460, 0.4 * bar.width())) if bar is not None else 460)
        width = self.result_label.maximumWidth() - 12
        self.result_label.setText(self.result_label.fontMetrics().elidedText(text, Qt.TextElideMode.ElideRight, width))
        self.result_label.setToolTip(text)
        self.result_label.setVisible(bool(text))

    def show_progress(self, text: str, fraction: float) -> None:
        """Show ``text`` on the left and the progress bar (``fraction`` < 0: busy without a known fraction)."""
        self.progress.show()
        self.cancel_button.show()
        if fraction < 0:
            self.progress.setRange(0, 0)
        else:
            self.progress.setRange(0, 100)
            self.progress.setValue(int(100 * fraction))
        self.progress.setTextVisible(fraction >= 0)
        self.progress.setToolTip(text)
        self.message(text)

    def hide_progress(self) -> None:
        """Hide the progress bar and Cancel."""
        self.progress.hide()
        self.cancel_button.hide()
