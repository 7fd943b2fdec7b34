"""The legend strip under the views: what the colours mean."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QRectF, Qt
from PySide6.QtGui import QColor, QImage, QPainter
from PySide6.QtWidgets import QSizePolicy, QWidget

from .colors import error_colormap


class LegendWidget(QWidget):
    """Explains the colouring: a colour swatch strip or an error scale, plus one line of text."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.mode = "none"
        self.text = ""
        self.vmax = 1.0
        self.unit = ""
        self.setFixedHeight(44)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self._corr_image = self._make_corr_image()
        self._err_image = self._make_err_image()
        self._conf_image = self._make_err_image(reverse=True)

    @staticmethod
    def _make_corr_image() -> QImage:
        # Three bars: the coordinate along principal axis 1, 2, 3 drives red, green, blue.
        w, h = 120, 24
        t = np.linspace(0.12, 0.95, w)
        rgb = np.full((h, w, 3), 0.12)
        for c in range(3):
            rgb[c * 8 : c * 8 + 7, :, c] = t
        rgb[[7, 15, 23]] = 1.0
        arr = np.ascontiguousarray((rgb * 255).astype(np.uint8))
        return QImage(arr.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()

    @staticmethod
    def _make_err_image(reverse: bool = False) -> QImage:
        w, h = 256, 16
        t = np.linspace(0, 1, w)
        rgb = error_colormap(t[::-1] if reverse else t)[None].repeat(h, 0)
        arr = np.ascontiguousarray((rgb * 255).astype(np.uint8))
        return QImage(arr.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()

    def show_correspondence(self, text: str) -> None:
        """Legend for the position code pulled back through the map."""
        self.mode, self.text = "correspondence", text
        self._fit_height()

    def show_error(self, vmax: float, text: str) -> None:
        """Legend for the error scale from 0 to ``vmax``."""
        self.mode, self.vmax, self.text = "error", float(vmax), text
        self._fit_height()

    def show_confidence(self, text: str) -> None:
        """Legend for the confidence scale: 0 (unreliable) to 1 (reliable)."""
        self.mode, self.text = "confidence", text
        self._fit_height()

    def show_text(self, text: str) -> None:
        """Text only."""
        self.mode, self.text = "none", text
        self._fit_height()

    def _text_left(self) -> float:
        return 8.0 + {"correspondence": 130, "error": 212, "confidence": 212}.get(self.mode, 0)

    def _fit_height(self) -> None:
        # as tall as the wrapped text needs (a narrow window wraps it onto more lines), at most 5 lines
        fm = self.fontMetrics()
        width = max(int(self.width() - self._text_left() - 6), 80)
        rect = fm.boundingRect(0, 0, width, 10_000, int(Qt.TextFlag.TextWordWrap), self.text)
        height = min(max(44, rect.height() + 8), 5 * fm.lineSpacing() + 8)
        if height != self.height():
            self.setFixedHeight(height)
        self.update()

    def resizeEvent(self, event) -> None:  # noqa: N802
        super().resizeEvent(event)
        if event.size().width() != event.oldSize().width():
            self._fit_height()

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(248, 248, 248))
        x = 8.0
        h = self.height()
        if self.mode == "correspondence":
            p.drawImage(QRectF(x, (h - 24) / 2, 120, 24), self._corr_image)
            x += 130
        elif self.mode == "error":
            p.drawImage(QRectF(x, 6, 200, 14), self._err_image)
            p.setPen(QColor(40, 40, 40))
            p.drawText(QRectF(x, 22, 100, h - 22), Qt.AlignmentFlag.AlignLeft, "0")
            p.drawText(QRectF(x + 100, 22, 100, h - 22), Qt.AlignmentFlag.AlignRight, f"≥ {self.vmax:.3g}")
            x += 212
        elif self.mode == "confidence":
            p.drawImage(QRectF(x, 6, 200, 14), self._conf_image)
            p.setPen(QColor(40, 40, 40))
            p.drawText(QRectF(x, 22, 100, h - 22), Qt.AlignmentFlag.AlignLeft, "0 unsure")
            p.drawText(QRectF(x + 100, 22, 100, h - 22), Qt.AlignmentFlag.AlignRight, "1 reliable")
            x += 212
        p.setPen(QColor(40, 40, 40))
        p.drawText(
            QRectF(x, 2, self.width() - x - 6, h - 4),
            Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignLeft | Qt.TextFlag.TextWordWrap,
            self.text,
        )
        p.end()
