"""The live plot beside the views: one curve per run, one point per refinement step; CQC curves.

Plotting library: **pyqtgraph**. It is made for live data in Qt (a curve update is one
``setData`` on numpy arrays, no scene re-layout), it takes numpy arrays directly, draws and grabs
under ``QT_QPA_PLATFORM=offscreen``, and is MIT-licensed and already in the ``app`` extra.
QtCharts ships with PySide6 but is licensed GPLv3/commercial only (not LGPL like the rest of Qt),
wants ``QPointF`` series filled point by point, and styles less easily.

Metric shown (``auto``): the mean geodesic error when ground truth is loaded, else the refiner
energy; coverage and Dirichlet smoothness can be chosen too (both need no ground truth). The x-axis
is the basis size k or the iteration. Earlier runs stay, thinner, for comparison (the paper's
Fig. 1, live); the **CQC** tab shows the cumulative error curves of the runs that ended with
ground truth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QPushButton, QTabWidget, QVBoxLayout, QWidget

METRICS = (
    ("auto", "Auto"),
    ("mean_error", "Mean geodesic error"),
    ("energy", "Energy"),
    ("coverage", "Coverage"),
    ("smoothness", "Dirichlet smoothness"),
)
METRIC_TIPS = {
    "auto": "the mean geodesic error with ground truth, else the refiner's energy",
    "mean_error": "mean geodesic error against the ground truth, in units of sqrt(area) of the source",
    "energy": "the refiner's own objective (Eq. 6 for IFM and MWP); lower is better",
    "coverage": "fraction of source vertices hit by the map (needs no ground truth)",
    "smoothness": "Dirichlet energy of the map, 1 for an isometry, higher is rougher (needs no ground truth)",
}
AXIS_TITLES = {
    "mean_error": "mean geodesic error (√area)",
    "energy": "energy",
    "coverage": "coverage (fraction of source)",
    "smoothness": "Dirichlet smoothness (1 = isometric)",
}
PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (23, 190, 207),
           (227, 119, 194), (140, 86, 75)]


def _pg():
    import pyqtgraph as pg

    pg.setConfigOptions(antialias=True, background="w", foreground="k")
    return pg


class PlotPanel(QWidget):
    """Live metric curves per run and CQC curves."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        pg = _pg()
        self.runs: dict[int, dict[str, Any]] = {}
        self.current: int | None = None
        self.has_gt = False
        self.metric = "auto"
        self.x_key = "k"
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        bar = QHBoxLayout()
        self.metric_box = QComboBox()
        for key, text in METRICS:
            self.metric_box.addItem(text, key)
            self.metric_box.setItemData(self.metric_box.count() - 1, METRIC_TIPS[key], Qt.ItemDataRole.ToolTipRole)
        self.metric_box.setToolTip("What the live plot shows for each step (Auto: the error with ground truth, "
                                   "else the energy)")
        self.metric_box.currentIndexChanged.connect(lambda _i: self.set_metric(self.metric_box.currentData()))
        self.x_box = QComboBox()
        self.x_box.addItem("x = k", "k")
        self.x_box.addItem("x = iteration", "step")
        self.x_box.setToolTip("x-axis: the basis size k or the iteration")
        self.x_box.currentIndexChanged.connect(lambda _i: self.set_x(self.x_box.currentData()))
        self.clear_button = QPushButton("Clear")
        self.clear_button.setToolTip("Forget the curves of earlier runs")
        self.clear_button.clicked.connect(self.clear_earlier)
        bar.addWidget(self.metric_box, 1)
        bar.addWidget(self.x_box)
        bar.addWidget(self.clear_button)
        lay.addLayout(bar)
        self.setMinimumWidth(260)
        self.tabs = QTabWidget()
        self.plot = pg.PlotWidget()
        self.plot.showGrid(x=True, y=True, alpha=0.25)
        self.legend = self.plot.addLegend(offset=(-8, 8), labelTextSize="8pt")
        self.cqc = pg.PlotWidget()
        self.cqc.showGrid(x=True, y=True, alpha=0.25)
        self.cqc.setLabel("bottom", "geodesic error threshold (√area)")
        self.cqc.setLabel("left", "fraction of points below it")
        self.cqc.setYRange(0, 1.0)
        self.cqc_legend = self.cqc.addLegend(offset=(-8, -8), labelTextSize="8pt")
        self.tabs.addTab(self.plot, "Live")
        self.tabs.addTab(self.cqc, "CQC")
        self.tabs.setTabEnabled(1, False)
        self.tabs.setTabToolTip(1, "Cumulative error curves, available once a run ends with ground truth")
        lay.addWidget(self.tabs, 1)
        self.caption = QLabel("Run the pipeline: each step adds a point.")
        self.caption.setWordWrap(True)
        self.caption.setAlignment(Qt.AlignmentFlag.AlignLeft)
        lay.addWidget(self.caption)
        self._update_axes()

    # --- what is shown -------------------------------------------------------------------------
    @property
    def shown_metric(self) -> str:
        """The metric key plotted now (``auto`` resolved)."""
        if self.metric != "auto":
            return self.metric
        return "mean_error" if self.has_gt else "energy"

    def set_ground_truth(self, present: bool) -> None:
        """Ground truth loaded or not (changes what ``auto`` shows)."""
        self.has_gt = bool(present)
        self._redraw_all()

    def set_metric(self, key: str) -> None:
        """Plot ``key`` (one of :data:`METRICS`)."""
        self.metric = key
        i = self.metric_box.findData(key)
        if i >= 0 and i != self.metric_box.currentIndex():
            self.metric_box.setCurrentIndex(i)
        self._redraw_all()

    def set_x(self, key: str) -> None:
        """x-axis: ``"k"`` or ``"step"``."""
        self.x_key = key
        i = self.x_box.findData(key)
        if i >= 0 and i != self.x_box.currentIndex():
            self.x_box.setCurrentIndex(i)
        self._redraw_all()

    def _update_axes(self) -> None:
        self.plot.setLabel("bottom", "basis size k" if self.x_key == "k" else "iteration")
        self.plot.setLabel("left", AXIS_TITLES[self.shown_metric])

    # --- runs ----------------------------------------------------------------------------------
    def _pen(self, run_id: int, current: bool):
        pg = _pg()
        colour = PALETTE[(run_id - 1) % len(PALETTE)]
        return pg.mkPen(colour, width=2.6 if current else 1.2), pg.mkBrush(colour)

    def begin_run(self, run_id: int, label: str) -> None:
        """A new run: earlier curves thin out, a new curve starts."""
        if run_id in self.runs:
            return
        self.current = run_id
        pen, brush = self._pen(run_id, True)
        curve = self.plot.plot([], [], pen=pen, symbol="o", symbolSize=5, symbolBrush=brush, symbolPen=None,
                               name=f"run {run_id}: {label}")
        self.runs[run_id] = {"label": label, "rows": [], "curve": curve, "cqc": None}
        for rid, r in self.runs.items():
            if rid != run_id:
                p, b = self._pen(rid, False)
                r["curve"].setPen(p)
                r["curve"].setSymbolSize(3)
        self.caption.setText(f"Run {run_id}: {label}")

    def add_point(self, run_id: int, row: dict[str, Any]) -> None:
        """Append one step's metrics to its run's curve."""
        if run_id not in self.runs:
            self.begin_run(run_id, str(row.get("label", "")))
        r = self.runs[run_id]
        r["rows"].append(dict(row))
        self._redraw(run_id)
        value = row.get(self.shown_metric, float("nan"))
        shown = f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else "n/a"
        self.caption.setText(
            f"Run {run_id}: {r['label']} · step {row['step']} · k = {row['k']} · "
            f"{self.shown_metric.replace('_', ' ')} {shown}")

    def _xy(self, rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
        m = self.shown_metric
        x = np.array([float(r["k"] if self.x_key == "k" else r["step"]) for r in rows])
        y = np.array([float(r.get(m, float("nan"))) for r in rows])
        ok = np.isfinite(y)
        return x[ok], y[ok]

    def _redraw(self, run_id: int) -> None:
        r = self.runs[run_id]
        x, y = self._xy(r["rows"])
        r["curve"].setData(x, y)

    def _redraw_all(self) -> None:
        self._update_axes()
        for rid in self.runs:
            self._redraw(rid)

    def point_count(self, run_id: int | None = None) -> int:
        """Points drawn for a run (default: the current one)."""
        rid = self.current if run_id is None else run_id
        if rid not in self.runs:
            return 0
        x, _ = self.runs[rid]["curve"].getData()
        return 0 if x is None else len(x)

    def set_cqc(self, run_id: int, errors: np.ndarray) -> float:
        """Add the CQC curve of a finished run; returns its AUC."""
        from corrkit.evaluation import cqc_auc, cqc_curve

        pg = _pg()
        thr, frac = cqc_curve(errors)
        auc = cqc_auc(errors)
        r = self.runs.get(run_id)
        label = r["label"] if r else ""
        colour = PALETTE[(run_id - 1) % len(PALETTE)]
        item = self.cqc.plot(thr, frac, pen=pg.mkPen(colour, width=2), name=f"run {run_id}: {label} (AUC {auc:.3f})")
        if r is not None:
            r["cqc"] = (item, auc)
        self.tabs.setTabEnabled(1, True)
        return auc

    def clear_earlier(self) -> None:
        """Remove every run's curves except the current one."""
        for rid in [rid for rid in self.runs if rid != self.current]:
            r = self.runs.pop(rid)
            self.plot.removeItem(r["curve"])
            if r["cqc"] is not None:
                self.cqc.removeItem(r["cqc"][0])
        self.legend.clear()
        for rid, r in self.runs.items():
            self.legend.addItem(r["curve"], f"run {rid}: {r['label']}")
        self.tabs.setTabEnabled(1, any(r["cqc"] is not None for r in self.runs.values()))

    def clear_all(self) -> None:
        """Remove every curve (another pair was opened)."""
        for r in self.runs.values():
            self.plot.removeItem(r["curve"])
            if r["cqc"] is not None:
                self.cqc.removeItem(r["cqc"][0])
        self.runs.clear()
        self.current = None
        self.legend.clear()
        self.cqc_legend.clear()
        self.tabs.setTabEnabled(1, False)
        self.caption.setText("Run the pipeline: each step adds a point.")

    def load_rows(self, rows: list[dict[str, Any]]) -> None:
        """Show the curves of saved runs (a restored session)."""
        from corrkit.export import runs_of

        for rid, rs in runs_of(rows).items():
            rid = int(rid)
            if rid in self.runs:
                continue
            self.begin_run(rid, str(rs[0].get("label", "")) + " (saved)")
            for row in rs:
                self.runs[rid]["rows"].append(dict(row))
            self._redraw(rid)
