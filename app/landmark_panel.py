"""The landmark table: name, colour, index on each shape, residual; select, rename, delete, move, suggest.

The *residual* of a landmark is how far the map disagrees with it: the geodesic distance on the
source (units of sqrt(area)) between its source vertex and where the map's last pointwise step
sent its target vertex, before the landmark was pinned (every landmark holds exactly in the
output map). A large residual marks a landmark the rest of the map does not agree with: placed
wrongly, or in a region the map gets wrong.
"""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor, QIcon, QPixmap
from PySide6.QtWidgets import (
    QAbstractItemView,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from corrkit.errors import CorrkitError

from .colors import landmark_color
from .interaction import Interaction
from .model import SessionModel

COL_NAME, COL_SOURCE, COL_TARGET, COL_RESIDUAL = 0, 1, 2, 3
#: Residuals above this (units of sqrt(area) of the source) are shown in red: about twice the
#: mean error of a good FAUST map.
RESIDUAL_WARN = 0.05


def _swatch(rgb) -> QIcon:
    pm = QPixmap(12, 12)
    pm.fill(QColor.fromRgbF(*[float(c) for c in rgb]))
    return QIcon(pm)


class LandmarkPanel(QWidget):
    """Table of landmark pairs bound to a :class:`SessionModel`.

    The move buttons put the :class:`~.interaction.Interaction` in move mode (the next click on
    that side moves the selected pair) and follow it. Emits ``error(str)`` when an edit is refused
    (the window shows it).
    """

    error = Signal(str)
    suggestRequested = Signal()

    def __init__(self, model: SessionModel, interaction: Interaction, correction=None, parent: QWidget | None = None):
        super().__init__(parent)
        self.model = model
        self.interaction = interaction
        self.correction = correction
        self._updating = False
        self.table = QTableWidget(0, 4, self)
        self.table.setHorizontalHeaderLabels(["Name", "Source", "Target", "Residual"])
        self.table.horizontalHeaderItem(COL_RESIDUAL).setToolTip(
            "How far the map disagrees with the landmark before it is pinned: the distance on the source "
            "(units of √area) from its source vertex to where the map sent its target vertex")
        self.table.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.table.setEditTriggers(
            QAbstractItemView.EditTrigger.DoubleClicked
            | QAbstractItemView.EditTrigger.EditKeyPressed
            | QAbstractItemView.EditTrigger.SelectedClicked
        )
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(COL_NAME, QHeaderView.ResizeMode.Stretch)
        # the numbers take what they need, so a narrow dock still shows the residual column
        for col in (COL_SOURCE, COL_TARGET, COL_RESIDUAL):
            header.setSectionResizeMode(col, QHeaderView.ResizeMode.ResizeToContents)
        self.table.verticalHeader().setVisible(False)
        self.table.setToolTip(
            "Indices are 0-based, in each mesh file's own vertex order. Double-click a name to rename."
        )
        self.hint = QLabel(self)
        self.hint.setWordWrap(True)
        self.move_source = QPushButton("Move on source", self)
        self.move_target = QPushButton("Move on target", self)
        self.delete = QPushButton("Delete", self)
        self.suggest = QPushButton("Suggest landmark", self)
        self.suggest.setToolTip("Show where one more landmark pair would help the map most, then click its "
                                "match on the source (S)")
        self.suggest.clicked.connect(self.suggestRequested)
        for b in (self.move_source, self.move_target):
            b.setCheckable(True)
        self.move_source.setToolTip("Then click the new position on the source view")
        self.move_target.setToolTip("Then click the new position on the target view")
        buttons = QHBoxLayout()
        for b in (self.move_source, self.move_target, self.delete):
            buttons.addWidget(b)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.hint)
        lay.addWidget(self.suggest)
        lay.addWidget(self.table)
        lay.addLayout(buttons)

        self.table.itemSelectionChanged.connect(self._on_table_selection)
        self.table.itemChanged.connect(self._on_item_changed)
        self.move_source.toggled.connect(lambda on: self._on_move(0, on))
        self.move_target.toggled.connect(lambda on: self._on_move(1, on))
        self.delete.clicked.connect(self.delete_selected)
        model.events.landmarks.connect(self.refresh)
        model.events.selection.connect(self._on_model_selection)
        model.events.map.connect(self._update_buttons)
        if correction is not None:
            correction.events.residuals.connect(self.refresh)
        interaction.events.changed.connect(self._on_interaction)
        self.refresh()
        self._on_interaction()

    # --- model -> table ----------------------------------------------------------------------------
    def refresh(self) -> None:
        """Rebuild the table from the model."""
        self._updating = True
        try:
            lms = self.model.landmarks
            self.table.setRowCount(len(lms))
            for row, lm in enumerate(lms):
                name = QTableWidgetItem(lm.name)
                name.setIcon(_swatch(landmark_color(lm.uid - 1)))
                name.setData(Qt.ItemDataRole.UserRole, lm.uid)
                self.table.setItem(row, COL_NAME, name)
                res = self.residual(lm)
                for col, value in ((COL_SOURCE, str(lm.source)), (COL_TARGET, str(lm.target)),
                                   (COL_RESIDUAL, "–" if res is None else f"{res:.3f}")):
                    it = QTableWidgetItem(value)
                    it.setFlags(it.flags() & ~Qt.ItemFlag.ItemIsEditable)
                    it.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                    self.table.setItem(row, col, it)
                cell = self.table.item(row, COL_RESIDUAL)
                if res is None:
                    cell.setToolTip("Not known yet: the map was not computed with this landmark")
                else:
                    cell.setToolTip(f"The map disagreed with this landmark by {res:.4f} √area before pinning")
                    if res > RESIDUAL_WARN:
                        cell.setForeground(QColor(200, 30, 30))
            self._select_row(self.model.index_of(self.model.selected_uid))
        finally:
            self._updating = False
        self._update_buttons()

    def residual(self, lm) -> float | None:
        """The landmark's residual before pinning in the shown map's computation (None when unknown)."""
        return None if self.correction is None else self.correction.residual(lm.source, lm.target)

    def set_hint(self, text: str) -> None:
        """The line of help above the table."""
        self.hint.setText(text)

    def _select_row(self, row: int | None) -> None:
        if row is None:
            self.table.clearSelection()
        else:
            self.table.selectRow(row)

    def _on_model_selection(self) -> None:
        self._updating = True
        try:
            self._select_row(self.model.index_of(self.model.selected_uid))
        finally:
            self._updating = False
        self._update_buttons()

    def _update_buttons(self) -> None:
        has = self.model.selected_uid is not None
        for b in (self.move_source, self.move_target, self.delete):
            b.setEnabled(has)
        self.suggest.setEnabled(self.model.p2p is not None)

    def _on_interaction(self) -> None:
        side = self.interaction.move_side
        for b, s in ((self.move_source, 0), (self.move_target, 1)):
            b.blockSignals(True)
            b.setChecked(side == s)
            b.blockSignals(False)
        self.set_hint(self.interaction.hint())

    # --- table -> model ----------------------------------------------------------------------------
    def selected_uid(self) -> int | None:
        """uid of the selected row."""
        rows = self.table.selectionModel().selectedRows()
        if not rows:
            return None
        item = self.table.item(rows[0].row(), COL_NAME)
        return None if item is None else item.data(Qt.ItemDataRole.UserRole)

    def _on_table_selection(self) -> None:
        if not self._updating:
            self.model.select(self.selected_uid())

    def _on_item_changed(self, item: QTableWidgetItem) -> None:
        if self._updating or item.column() != COL_NAME:
            return
        uid = item.data(Qt.ItemDataRole.UserRole)
        try:
            self.model.rename_landmark(uid, item.text())
        except CorrkitError as exc:
            self.error.emit(str(exc))
            self.refresh()

    def delete_selected(self) -> None:
        """Delete the selected landmark (undoable)."""
        uid = self.model.selected_uid
        if uid is not None:
            self.model.delete_landmark(uid)

    def _on_move(self, side: int, on: bool) -> None:
        self.interaction.set_move(side if on else None)

    def move_side(self) -> int | None:
        """The side (0 source, 1 target) waiting for a re-pick, or None."""
        return self.interaction.move_side
