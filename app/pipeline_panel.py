"""The pipeline panel: initialiser and refiner choice, generated parameter forms, presets, run controls.

Every form comes from the plugins' declarations (:mod:`.param_form`), so third-party plugins
registered through the ``corrkit.plugins`` entry point get forms too. The refiner list also offers
*variants*: a plugin with other defaults (IFM* is ``ifm`` with ``samples=500``, the accelerated
variant of the paper).

Below them, a row with the point clouds' ``cloud_normals`` setting (:mod:`corrkit.cloud_normals`), its editor
generated from the same kind of declaration (:func:`corrkit.cloud_normals.cloud_normals_param`).

Presets are JSON files::

    {"corrkit_preset": 1, "initialiser": {"name": "fmap", "params": {...}},
     "refiner": {"name": "ifm", "variant": "ifm*", "params": {...}}, "cloud_normals": "gate"}

holding only the parameters (and a ``cloud_normals`` setting) that differ from the declared defaults.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QFrame,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QScrollArea,
    QSizePolicy,
    QStackedWidget,
    QVBoxLayout,
    QWidget,
)

from corrkit.errors import CorrkitError, ParameterError

from .param_form import ParamEditor, ParamForm, param_tooltip

PRESET_VERSION = 1

#: Refiner variants: (key, label, plugin name, parameter overrides).
VARIANTS = (("ifm*", "IFM* (accelerated: ifm on 500 samples)", "ifm", {"samples": 500}),)
#: Order of the built-in refiners in the list (others follow in registration order).
PREFERRED = ("ifm", "ifm*", "zoomout", "mwp", "icp", "nn")


class _Choice:
    """One entry of a plugin list: a spec, maybe with other defaults, and its form."""

    def __init__(self, key: str, label: str, spec, overrides: dict[str, Any] | None = None):
        self.key, self.label, self.spec = key, label, spec
        self.overrides = dict(overrides or {})
        self.form = ParamForm(spec)
        if self.overrides:
            self.form.set_values(self.overrides)

    def reset(self) -> None:
        self.form.set_values(self.overrides, reset=True)


class PluginChooser(QGroupBox):
    """A combo box of plugins of one kind with a stacked, generated parameter form for each."""

    changed = Signal()

    def __init__(self, title: str, kind: str, variants=(), parent: QWidget | None = None):
        super().__init__(title, parent)
        self.kind = kind
        self.variants = variants
        self.choices: list[_Choice] = []
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        self.combo = QComboBox()
        self.combo.currentIndexChanged.connect(self._on_index)
        lay.addWidget(self.combo)
        self.description = QLabel()
        self.description.setWordWrap(True)
        self.description.setStyleSheet("color: #555; font-size: 8pt;")
        self.description.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.description.setMaximumHeight(4 * self.description.fontMetrics().lineSpacing() + 4)
        self.description.setAlignment(Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignLeft)
        lay.addWidget(self.description)
        self.stack = QStackedWidget()
        self.scroll = QScrollArea()
        self.scroll.setWidgetResizable(True)
        self.scroll.setFrameShape(QFrame.Shape.NoFrame)
        self.scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.scroll.setMinimumHeight(80)  # the window fits 1000x650 with both forms
        self.scroll.setWidget(self.stack)
        lay.addWidget(self.scroll, 1)
        self.reload()

    def reload(self) -> None:
        """Rebuild the list and forms from the registry (keeps the current choice when it still exists)."""
        from corrkit.registry import registry

        keep = self.current_key() if self.choices else None
        self.combo.blockSignals(True)
        self.combo.clear()
        while self.stack.count():
            w = self.stack.widget(0)
            self.stack.removeWidget(w)
            w.deleteLater()
        self.choices = []
        reg = registry()
        specs = {s.name: s for s in reg.of_kind(self.kind)}
        entries: list[_Choice] = []
        for s in specs.values():
            entries.append(_Choice(s.name, f"{s.title} [{s.name}]", s))
        for key, label, name, overrides in self.variants:
            if name in specs:
                entries.append(_Choice(key, label, specs[name], overrides))
        order = {k: i for i, k in enumerate(PREFERRED)}
        entries.sort(key=lambda c: order.get(c.key, len(order)))
        for c in entries:
            self.choices.append(c)
            self.combo.addItem(c.label, c.key)
            self.combo.setItemData(self.combo.count() - 1, c.spec.description, Qt.ItemDataRole.ToolTipRole)
            c.form.changed.connect(self.changed)
            self.stack.addWidget(c.form)
        self.combo.blockSignals(False)
        if keep is not None and self.select(keep):
            return
        if self.choices:
            self.combo.setCurrentIndex(0)
            self._on_index(0)

    def _on_index(self, i: int) -> None:
        if 0 <= i < len(self.choices):
            c = self.choices[i]
            self.stack.setCurrentWidget(c.form)
            src = f" — from {c.spec.source}" if c.spec.source else ""
            self.description.setText(c.spec.description + src)
            self.description.setToolTip(c.spec.description + src)
            self.changed.emit()

    def current(self) -> _Choice | None:
        """The selected entry."""
        i = self.combo.currentIndex()
        return self.choices[i] if 0 <= i < len(self.choices) else None

    def current_key(self) -> str | None:
        """Key of the selected entry (plugin name or variant key)."""
        c = self.current()
        return c.key if c else None

    def select(self, key: str) -> bool:
        """Select an entry by plugin name or variant key; False if there is none."""
        for i, c in enumerate(self.choices):
            if c.key == key:
                self.combo.setCurrentIndex(i)
                self._on_index(i)
                return True
        return False

    def form(self, key: str | None = None) -> ParamForm:
        """The form of an entry (default: the selected one)."""
        if key is None:
            return self.current().form
        return next(c.form for c in self.choices if c.key == key)


class PipelinePanel(QWidget):
    """Initialiser and refiner choice with generated forms, presets and the run buttons.

    Buttons only emit signals; the window's :class:`~.workbench.Workbench` drives the
    :class:`~.run_controller.RunController`.
    """

    runRequested = Signal()
    stepRequested = Signal()
    pauseRequested = Signal()
    resumeRequested = Signal()
    cancelRequested = Signal()
    resetRequested = Signal()
    reinitRequested = Signal()
    copyCommandRequested = Signal()
    savePresetRequested = Signal()
    loadPresetRequested = Signal()

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.init_chooser = PluginChooser("Initial map", "initialiser")
        self.refiner_chooser = PluginChooser("Refinement", "refiner", VARIANTS)
        self.init_chooser.setSizePolicy(QSizePolicy.Policy.Preferred, QSizePolicy.Policy.Expanding)
        lay.addWidget(self.init_chooser, 2)
        lay.addWidget(self.refiner_chooser, 3)
        self.clouds_box = self._cloud_normals_box()
        lay.addWidget(self.clouds_box)

        presets = QHBoxLayout()
        self.save_preset_button = QPushButton("Save preset…")
        self.load_preset_button = QPushButton("Load preset…")
        self.defaults_button = QPushButton("Defaults")
        self.defaults_button.setToolTip("Every parameter of the chosen plugins back to its default")
        self.save_preset_button.clicked.connect(self.savePresetRequested)
        self.load_preset_button.clicked.connect(self.loadPresetRequested)
        self.defaults_button.clicked.connect(self.reset_defaults)
        for b in (self.save_preset_button, self.load_preset_button, self.defaults_button):
            presets.addWidget(b)
        lay.addLayout(presets)

        grid = QGridLayout()
        self.run_button = QPushButton("Run")
        self.step_button = QPushButton("Step")
        self.pause_button = QPushButton("Pause")
        self.resume_button = QPushButton("Resume")
        self.cancel_button = QPushButton("Cancel")
        self.reset_button = QPushButton("Reset")
        tips = {
            self.run_button: "Compute the initial map and refine to the end; continues a paused or stepped run (F5)",
            self.step_button: "One step: the initial map first, then exactly one refiner iteration (F6)",
            self.pause_button: "Stop after the step in progress",
            self.resume_button: "Continue a paused run to the end",
            self.cancel_button: "Stop the run; the map of the last completed step stays",
            self.reset_button: "Stop and show the initial map again",
        }
        for k, (b, sig) in enumerate(((self.run_button, self.runRequested), (self.step_button, self.stepRequested),
                                      (self.pause_button, self.pauseRequested),
                                      (self.resume_button, self.resumeRequested),
                                      (self.cancel_button, self.cancelRequested),
                                      (self.reset_button, self.resetRequested))):
            b.setToolTip(tips[b])
            b.clicked.connect(sig)
            grid.addWidget(b, k // 3, k % 3)
        lay.addLayout(grid)

        self.stale_frame = QFrame()
        self.stale_frame.setStyleSheet("QFrame { background: #fff3cd; border: 1px solid #e0c060; }")
        sf = QHBoxLayout(self.stale_frame)
        sf.setContentsMargins(6, 4, 6, 4)
        self.stale_label = QLabel("Landmarks changed: the map is stale.")
        self.stale_label.setWordWrap(True)
        self.reinit_button = QPushButton("Re-run initial map")
        self.reinit_button.setToolTip("Compute the initial map again with the current landmarks")
        self.reinit_button.clicked.connect(self.reinitRequested)
        sf.addWidget(self.stale_label, 1)
        sf.addWidget(self.reinit_button)
        self.stale_frame.hide()
        lay.addWidget(self.stale_frame)

        self.status_label = QLabel("Open a pair, choose the methods, then Run or Step.")
        self.status_label.setWordWrap(True)
        self.status_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        lay.addWidget(self.status_label)
        self.k_label = QLabel("k = –")
        self.time_label = QLabel("step time –")
        info = QHBoxLayout()
        info.addWidget(self.k_label)
        info.addWidget(self.time_label, 1)
        lay.addLayout(info)
        self.copy_button = QPushButton("Copy as command")
        self.copy_button.setToolTip("Put the equivalent 'corrkit match …' line on the clipboard")
        self.copy_button.clicked.connect(self.copyCommandRequested)
        lay.addWidget(self.copy_button)
        self.set_mode("idle", has_pair=False, has_run=False)

    def _cloud_normals_box(self) -> QWidget:
        """The point clouds' ``cloud_normals`` row, its editor made from the setting's declaration (one
        row without a frame: the window still fits 1000x650)."""
        from corrkit.cloud_normals import cloud_normals_param

        box = QWidget()
        row = QHBoxLayout(box)
        row.setContentsMargins(4, 0, 4, 0)
        param = cloud_normals_param()
        self.cloud_normals_editor = ParamEditor(param)
        label = QLabel(f"Point clouds: {param.name}")
        label.setToolTip(param_tooltip(param))
        row.addWidget(label)
        row.addWidget(self.cloud_normals_editor, 1)
        return box

    # --- state shown -----------------------------------------------------------------------------
    def set_mode(self, mode: str, has_pair: bool, has_run: bool) -> None:
        """Enable the buttons that make sense in ``mode`` (idle, running, stepping, paused)."""
        active = mode in ("running", "stepping", "paused")
        self.run_button.setEnabled(has_pair and mode != "running")  # Run also continues a paused run
        self.step_button.setEnabled(has_pair and mode in ("idle", "paused", "stepping"))
        self.pause_button.setEnabled(mode in ("running", "stepping"))
        self.resume_button.setEnabled(mode == "paused")
        self.cancel_button.setEnabled(active)
        self.reset_button.setEnabled(has_pair and (active or has_run))
        self.copy_button.setEnabled(has_pair)
        for w in (self.init_chooser, self.refiner_chooser, self.clouds_box, self.load_preset_button,
                  self.defaults_button):
            w.setEnabled(not active)

    def set_stale(self, stale: bool) -> None:
        """Show or hide the 'landmarks changed' banner."""
        self.stale_frame.setVisible(bool(stale))

    def show_step(self, k: int, step: int, seconds: float, ui_ms: float | None = None) -> None:
        """Show the current basis size and the last step's time."""
        self.k_label.setText(f"k = {k}")
        ui = f" · UI {ui_ms:.0f} ms" if ui_ms is not None else ""
        self.time_label.setText(f"step {step}: {seconds * 1000:.0f} ms{ui}")

    # --- settings ----------------------------------------------------------------------------------
    def settings(self):
        """The chosen plugins and their parameters as a :class:`~.run_settings.RunSettings`."""
        from .run_settings import RunSettings

        ic, rc = self.init_chooser.current(), self.refiner_chooser.current()
        if ic is None or rc is None:
            raise CorrkitError("no initialiser or refiner is registered", fix="Check 'corrkit plugins'.")
        label = rc.key
        extra = {k: v for k, v in rc.form.changed_values().items() if k not in rc.overrides}
        if extra:
            label += " (" + ", ".join(f"{k}={v}" for k, v in extra.items()) + ")"
        return RunSettings(ic.spec.name, ic.form.values(), rc.spec.name, rc.form.values(), label,
                           self.cloud_normals_editor.value())

    def reset_defaults(self) -> None:
        """Parameters of the selected plugins back to their defaults (variants: their own defaults)."""
        for chooser in (self.init_chooser, self.refiner_chooser):
            c = chooser.current()
            if c is not None:
                c.reset()
        self.cloud_normals_editor.set_value(self.cloud_normals_editor.param.default)

    def preset(self) -> dict[str, Any]:
        """The current choice as preset data (only values that differ from the defaults)."""
        ic, rc = self.init_chooser.current(), self.refiner_chooser.current()
        data = {
            "corrkit_preset": PRESET_VERSION,
            "initialiser": {"name": ic.spec.name, "params": ic.form.changed_values()},
            "refiner": {"name": rc.spec.name, "variant": rc.key if rc.key != rc.spec.name else None,
                        "params": rc.form.changed_values()},
        }
        if not self.cloud_normals_editor.is_default():  # (presets without it keep their meaning: the default)
            data["cloud_normals"] = self.cloud_normals_editor.value()
        return data

    def apply_preset(self, data: dict[str, Any], source: str = "preset") -> None:
        """Select plugins and set parameters from preset (or session) data; raises ParameterError."""
        try:
            ini, ref = data["initialiser"], data["refiner"]
            pairs = ((self.init_chooser, ini.get("name"), None), (self.refiner_chooser, ref.get("name"),
                                                                  ref.get("variant")))
        except (KeyError, TypeError, AttributeError):
            raise ParameterError(f"{source}: not a corrkit preset (needs 'initialiser' and 'refiner')") from None
        for chooser, name, variant in pairs:
            if not (variant and chooser.select(variant)) and not chooser.select(name):
                raise ParameterError(
                    f"{source}: no {chooser.kind} called '{name}' is installed",
                    fix="Install the plugin, or edit the preset ('corrkit plugins' lists what is installed).")
        for chooser, d in ((self.init_chooser, ini), (self.refiner_chooser, ref)):
            c = chooser.current()
            values = dict(c.overrides)
            values.update(d.get("params") or {})
            c.form.set_values(values, reset=True)
        editor = self.cloud_normals_editor
        editor.set_value(data.get("cloud_normals") or editor.param.default)  # (an unknown value: ParameterError)

    def save_preset(self, path) -> Path:
        """Write the current choice as a preset JSON file."""
        from corrkit.atomicio import write_text

        path = Path(path)
        write_text(path, json.dumps(self.preset(), indent=1) + "\n")  # atomic; OutputError names the problem
        return path

    def load_preset(self, path) -> None:
        """Read a preset JSON file and apply it."""
        from corrkit.inputs import read_input_bytes
        from corrkit.jsoncheck import JsonReader

        path = Path(path)
        data = JsonReader(path, fix="Load a file saved by 'Save preset'.").parse(read_input_bytes(path, "preset file"))
        if not isinstance(data, dict) or "corrkit_preset" not in data:
            raise CorrkitError("is not a corrkit preset file", path=path, fix="Load a file saved by 'Save preset'.")
        self.apply_preset(data, source=str(path))
