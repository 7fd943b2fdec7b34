"""Parameter forms generated from plugin declarations (:class:`corrkit.registry.Param`).

No plugin has a hand-written form: each declared parameter becomes one editor chosen by its type
(int: spin box, float: double spin box, bool: check box, choice: combo box, str: line edit), with
its declared range, its default, and its help text (plus range and default) as the tooltip.
Optional parameters get a check box in front: unchecked means ``None`` ("none" on the command line).
"""

from __future__ import annotations

import math
from typing import Any

from PySide6.QtCore import Signal
from PySide6.QtGui import QFont
from PySide6.QtWidgets import (
    QAbstractSpinBox,
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QSpinBox,
    QWidget,
)

INT_LIMIT = 2_000_000_000


def param_tooltip(p) -> str:
    """The tooltip of a parameter: its help, then type, range and default."""
    rng = ""
    if p.choices:
        rng = "one of " + ", ".join(p.choices)
    elif p.low is not None or p.high is not None:
        lo = "" if p.low is None else f"{p.low:g}"
        hi = "" if p.high is None else f"{p.high:g}"
        rng = f"range [{lo} .. {hi}]"
    parts = [p.help, f"{p.type}" + (f", {rng}" if rng else "") + f"; default {p.default!r}"]
    if p.optional:
        parts.append("Untick to leave it unset (none).")
    return "\n".join(parts)


class ParamEditor(QWidget):
    """One parameter's editor; ``value()`` returns the typed value (None when unset)."""

    changed = Signal()

    def __init__(self, param, parent: QWidget | None = None):
        super().__init__(parent)
        self.param = p = param
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.enable: QCheckBox | None = None
        if p.optional:
            self.enable = QCheckBox()
            self.enable.setToolTip("set a value (unticked: none)")
            self.enable.toggled.connect(self._on_enable)
            lay.addWidget(self.enable)
        if p.type == "int":
            w = QSpinBox()
            w.setRange(int(p.low) if p.low is not None else -INT_LIMIT,
                       int(p.high) if p.high is not None else INT_LIMIT)
            w.valueChanged.connect(self.changed)
        elif p.type == "float":
            w = QDoubleSpinBox()
            w.setDecimals(6)
            w.setStepType(QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
            w.setRange(float(p.low) if p.low is not None else -1e12, float(p.high) if p.high is not None else 1e12)
            w.valueChanged.connect(self.changed)
        elif p.type == "bool":
            w = QCheckBox()
            w.toggled.connect(self.changed)
        elif p.type == "choice":
            w = QComboBox()
            w.addItems(list(p.choices))
            w.currentIndexChanged.connect(self.changed)
        else:
            w = QLineEdit()
            w.textChanged.connect(self.changed)
        self.widget = w
        lay.addWidget(w, 1)
        tip = param_tooltip(p)
        self.setToolTip(tip)
        w.setToolTip(tip)
        self.set_value(p.default)

    def _on_enable(self, on: bool) -> None:
        self.widget.setEnabled(on)
        self.changed.emit()

    def value(self) -> Any:
        """The current value, typed as declared (None when an optional parameter is unset)."""
        if self.enable is not None and not self.enable.isChecked():
            return None
        w, t = self.widget, self.param.type
        if t in ("int", "float"):
            return w.value()
        if t == "bool":
            return w.isChecked()
        if t == "choice":
            return w.currentText()
        return w.text()

    def set_value(self, value: Any) -> None:
        """Show ``value`` (coerced by the declaration; None unticks an optional parameter)."""
        p, w = self.param, self.widget
        if value is None:
            if self.enable is not None:
                self.enable.setChecked(False)
                self.widget.setEnabled(False)
                self.changed.emit()
            return
        value = p.coerce(value)
        if self.enable is not None:
            self.enable.setChecked(True)
            w.setEnabled(True)
        if p.type == "int":
            w.setValue(int(value))
        elif p.type == "float":
            w.setValue(float(value))
        elif p.type == "bool":
            w.setChecked(bool(value))
        elif p.type == "choice":
            w.setCurrentIndex(list(p.choices).index(value))
        else:
            w.setText(str(value))

    def is_default(self) -> bool:
        """True when the value equals the declared default."""
        v, d = self.value(), self.param.default
        if isinstance(v, float) and d is not None:
            return math.isclose(v, float(d), rel_tol=1e-9, abs_tol=1e-12)
        return v == d


class ParamForm(QWidget):
    """A form for every parameter of one :class:`~corrkit.registry.PluginSpec`.

    Labels of parameters that differ from their defaults are bold, so a glance shows what was changed.
    """

    changed = Signal()

    def __init__(self, spec, parent: QWidget | None = None):
        super().__init__(parent)
        self.spec = spec
        self.editors: dict[str, ParamEditor] = {}
        self.labels: dict[str, QLabel] = {}
        form = QFormLayout(self)
        form.setContentsMargins(4, 4, 4, 4)
        form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        if not spec.params:
            form.addRow(QLabel("(no parameters)"))
        for p in spec.params:
            ed = ParamEditor(p)
            label = QLabel(p.name)
            label.setToolTip(param_tooltip(p))
            ed.changed.connect(self._on_changed)
            self.editors[p.name] = ed
            self.labels[p.name] = label
            form.addRow(label, ed)
        self._on_changed()

    def _on_changed(self) -> None:
        for name, ed in self.editors.items():
            f = QFont(self.labels[name].font())
            f.setBold(not ed.is_default())
            self.labels[name].setFont(f)
        self.changed.emit()

    def values(self) -> dict[str, Any]:
        """Every parameter's value (checked against the declarations by ``spec.resolve``)."""
        return self.spec.resolve({n: ed.value() for n, ed in self.editors.items()})

    def changed_values(self) -> dict[str, Any]:
        """Only the parameters that differ from their defaults."""
        return {n: ed.value() for n, ed in self.editors.items() if not ed.is_default()}

    def set_values(self, values: dict[str, Any], reset: bool = True) -> None:
        """Show ``values`` (others back to their defaults when ``reset``); unknown names raise ParameterError."""
        values = self.spec.without_retired(values)  # sessions saved before a parameter was removed
        for name in values:
            self.spec.param(name)  # raises for an unknown name
        for name, ed in self.editors.items():
            if name in values:
                ed.set_value(values[name])
            elif reset:
                ed.set_value(ed.param.default)
        self._on_changed()

    def reset_defaults(self) -> None:
        """Every parameter back to its declared default."""
        self.set_values({}, reset=True)
