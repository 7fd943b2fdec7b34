"""What a 3D view draws over its rendered image: the landmark labels and the title line.

Plain functions on a :class:`QPainter` and arrays, used by :class:`corrkit_app.view.MeshView`:
:func:`unhidden_markers` decides which marker spheres the surface does not hide (by ray casting
five points of each sphere), :func:`draw_labels` writes the labels beside their markers and
:func:`draw_title` the view's title and vertex count so that nothing overlaps in a narrow pane.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QFont, QFontMetrics, QPainter, QPen

from .renderer import BACKGROUND


def unhidden_markers(camera, picker, points: np.ndarray, radius: float) -> np.ndarray:
    """True for each marker sphere (centres ``points (l, 3)``, ``radius``) the surface does not fully hide.

    A marker counts as seen when any of five points of its sphere (front, left, right, top, bottom
    as seen from ``camera``) is visible by ``picker``'s ray casting: its centre alone would hide
    the label of a marker half sunk in the surface.
    """
    R = camera.R
    to_eye = camera.eye - points
    to_eye /= np.maximum(np.linalg.norm(to_eye, axis=1, keepdims=True), 1e-300)
    probes = [points + radius * to_eye] + [points + 0.5 * radius * to_eye + radius * s * R[a]
                                           for a in (0, 1) for s in (-1, 1)]
    vis = np.zeros(len(points), bool)
    for probe in probes:
        vis |= picker.visible(camera.eye, probe, 0.05 * radius)
    return vis


def draw_labels(p: QPainter, labels: list[tuple[QPointF, str, np.ndarray]], width: int) -> None:
    """Each ``(widget position, text, rgb)`` label in bold, outlined in white, beside its marker.

    ``width``: the view's width (a label that would leave it goes on the marker's left). The bold
    font stays set on ``p`` (the title drawn after it is bold too, as it always was over a shape).
    """
    font = QFont(p.font())
    font.setBold(True)
    p.setFont(font)
    fm = QFontMetrics(font)
    for pos, text, rgb in labels:
        # beside the marker on the right, or on its left where the text would leave the view
        right = pos.x() + 7 + fm.horizontalAdvance(text) <= width - 2
        off = QPointF(7, -7) if right else QPointF(-7 - fm.horizontalAdvance(text), -7)
        p.setPen(QPen(QColor(255, 255, 255)))
        for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            p.drawText(pos + off + QPointF(dx, dy), text)
        p.setPen(QPen(QColor.fromRgbF(*[float(c) for c in rgb])))
        p.drawText(pos + off, text)


def title_lines(fm: QFontMetrics, title: str, info: str, width: int) -> int:
    """How many lines :func:`draw_title` takes in a view ``width`` wide: 1 when the title and ``info``
    share the first line, else 2."""
    info_w = fm.horizontalAdvance(info) if info else 0
    return 1 if not info or fm.horizontalAdvance(title) + 16 + info_w <= width - 16 else 2


def title_margin(font: QFont, title: str, info: str, width: int) -> float:
    """Widget rows at the top a view's home framing leaves free for its title: the two lines when
    the vertex count goes to the second line (a narrow pane, where the shape's head would run under
    it), else none (a wide pane's title sits beside a centred shape)."""
    bold = QFont(font)
    bold.setBold(True)  # as drawn over a shape (draw_labels leaves the painter bold)
    fm = QFontMetrics(bold)
    if title_lines(fm, title, info, width) == 1:
        return 0.0
    return 6 + fm.lineSpacing() + 2 + 20 + 4


def draw_title(p: QPainter, title: str, info: str, width: int, button_x: int) -> None:
    """The ``title`` on the left and ``info`` (the vertex count) on the right of a view ``width`` wide.

    They share the first line when both fit; otherwise ``info`` moves to the second line (left,
    up to the Reset button at ``button_x``) and the title is elided, so nothing overlaps. Each text
    sits on a translucent box of the background colour: a shape that reaches the top of a narrow
    pane (or a zoomed one) runs under the text instead of through it.
    """
    fm = QFontMetrics(p.font())
    w = width - 16
    info_w = fm.horizontalAdvance(info) if info else 0
    one_line = title_lines(fm, title, info, width) == 1
    title_w = w - (info_w + 16 if one_line and info else 0)
    _boxed_text(p, QRectF(8, 6, title_w, 20), Qt.AlignmentFlag.AlignLeft,
                fm.elidedText(title, Qt.TextElideMode.ElideMiddle, int(title_w)), QColor(60, 60, 60))
    if info:
        room = button_x - 14 if not one_line else w
        rect = QRectF(8, 6, w, 20) if one_line else QRectF(8, 6 + fm.lineSpacing() + 2, max(room, 0), 20)
        align = Qt.AlignmentFlag.AlignRight if one_line else Qt.AlignmentFlag.AlignLeft
        _boxed_text(p, rect, align, fm.elidedText(info, Qt.TextElideMode.ElideRight, int(rect.width())),
                    QColor(90, 90, 90))


def _boxed_text(p: QPainter, rect: QRectF, align, text: str, colour: QColor) -> None:
    if not text:
        return
    used = p.boundingRect(rect, align, text)
    box = QColor.fromRgbF(*BACKGROUND)
    box.setAlpha(200)
    p.fillRect(used.adjusted(-3, -1, 3, 1), box)
    p.setPen(colour)
    p.drawText(rect, align, text)
