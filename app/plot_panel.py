"""The live plot beside the views: one curve per run, one point per refinement step; CQC curves.

Plotting library: **pyqtgraph**. It is made for live data in Qt (a curve update is one
``setData`` on numpy arrays, no scene re-layout), it takes numpy arrays directly, draws and grabs
under ``QT_QPA_PLATFORM=offscreen``, and is MIT-licensed and already in the ``app`` extra.
QtCharts ships with PySide6 but is licensed GPLv3/commercial only (not LGPL like the rest of Qt),
wants ``QPointF`` series filled point by point, and styles less easily.

Metric shown (``auto``): the mean geodesic error when ground truth is loaded; without it the mean
confidence of the map (:mod:`corrkit.confidence`) when the steps carry it, else the coverage.
Every metric's axis title says which way is better, and none is plotted against a direction it
does not have: the refiner's energy grows with the basis size k, so it is shown divided by k_N
("energy per basis function", comparable between steps of equal k only). Values computed on the
refiner's samples (IFM* before its dense steps) form their own series (hollow markers, dashed)
and are never joined to values computed on every vertex. The x-axis is the basis size k or the
iteration. Axes show plain numbers (no SI-prefix rescaling). Earlier runs stay, thinner, for
comparison (the paper's Fig. 1, live); the **CQC** tab shows the cumulative error curves of the
runs that ended with ground truth.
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
    ("confidence", "Mean confidence"),
    ("coverage", "Coverage"),
    ("smoothness", "Dirichlet energy"),
    ("energy_per_k", "Energy per basis function"),
)
METRIC_TIPS = {
    "auto": "the mean geodesic error with ground truth; without it the mean confidence (else the coverage)",
    "mean_error": "mean geodesic error against the ground truth, in units of sqrt(area) of the source; lower is better",
    "confidence": "mean over the target of the map's confidence (1 = reliable), needs no ground truth; "
                  "higher is better",
    "coverage": "fraction of source vertices hit by the map, needs no ground truth; higher is better",
    "smoothness": "Dirichlet energy of the map, 1 for an isometry, higher is rougher; needs no ground truth",
    "energy_per_k": "the refiner's objective (Eq. 6 for IFM and MWP) divided by k_N; the refiner lowers it at "
                    "each size, but it is not comparable across sizes",
}
AXIS_TITLES = {
    "mean_error": "mean geodesic error (√area), lower is better",
    "confidence": "mean confidence, higher is better",
    "coverage": "coverage (fraction of source), higher is better",
    "smoothness": "Dirichlet energy (1 = isometric), lower is smoother",
    "energy_per_k": "refiner energy / k_N (compare runs at equal k)",
}
#: Metrics whose curves rise as the map improves: their legend sits bottom right, out of the way of
#: the curve's end (which the other metrics' falling curves reach there instead).
RISING_METRICS = ("confidence", "coverage")
#: Metrics in [0, 1], and the smallest y-span the plot shows them with.
FRACTIONS, FRACTION_MIN_SPAN = ("confidence", "coverage"), 0.05
#: Metrics whose values a refiner on samples computes on the samples only (a series of their own).
SAMPLED_METRICS = ("energy_per_k",)
PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (23, 190, 207),
           (227, 119, 194), (140, 86, 75)]


def metric_value(row: dict[str, Any], key: str) -> float:
    """The value plotted for ``key`` from one metrics row (NaN when the row lacks it)."""
    if key == "energy_per_k":
        kN = row.get("k_N") or row.get("k") or 0
        e = row.get("energy", float("nan"))
        return float(e) / kN if kN and isinstance(e, (int, float)) else float("nan")
    v = row.get(key, float("nan"))
    return float(v) if isinstance(v, (int, float)) else float("nan")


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
        self.metric_key = "auto"
        self.x_key = "k"
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        bar = QHBoxLayout()
        self.metric_box = QComboBox()
        for key, text in METRICS:
            self.metric_box.addItem(text, key)
            self.metric_box.setItemData(self.metric_box.count() - 1, METRIC_TIPS[key], Qt.ItemDataRole.ToolTipRole)
        self.metric_box.setToolTip("What the live plot shows for each step (Auto: the error with ground truth, "
                                   "else the mean confidence or the coverage)")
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
        for name in ("left", "bottom"):
            self.plot.getAxis(name).enableAutoSIPrefix(False)  # plain numbers, never "850 (x0.001)"
        # A light box keeps the legend readable where a curve passes under it.
        legend_box = {"labelTextSize": "8pt", "brush": pg.mkBrush(255, 255, 255, 200), "pen": pg.mkPen(200, 200, 200)}
        self.legend = self.plot.addLegend(offset=(-8, 8), **legend_box)
        self.cqc = pg.PlotWidget()
        self.cqc.showGrid(x=True, y=True, alpha=0.25)
        for name in ("left", "bottom"):
            self.cqc.getAxis(name).enableAutoSIPrefix(False)
        self.cqc.setLabel("bottom", "geodesic error threshold (√area)")
        self.cqc.setLabel("left", "fraction of points below it")
        self.cqc.setYRange(0, 1.0)
        self.cqc_legend = self.cqc.addLegend(offset=(-8, -8), **legend_box)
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
        if self.metric_key != "auto":
            return self.metric_key
        if self.has_gt:
            return "mean_error"
        rows = [r for run in self.runs.values() for r in run["rows"]]
        return "confidence" if any(math.isfinite(metric_value(r, "confidence")) for r in rows) else "coverage"

    def set_ground_truth(self, present: bool) -> None:
        """Ground truth loaded or not (changes what ``auto`` shows)."""
        self.has_gt = bool(present)
        self._redraw_all()

    def set_metric(self, key: str) -> None:
        """Plot ``key`` (one of :data:`METRICS`)."""
        self.metric_key = key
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
        corner = (1, 1) if self.shown_metric in RISING_METRICS else (1, 0)
        self.legend.anchor(itemPos=corner, parentPos=corner, offset=(-8, -8 if corner[1] else 8))

    # --- runs ----------------------------------------------------------------------------------
    def _pen(self, run_id: int, current: bool):
        pg = _pg()
        colour = PALETTE[(run_id - 1) % len(PALETTE)]
        return pg.mkPen(colour, width=2.6 if current else 1.2), pg.mkBrush(colour)

    def begin_run(self, run_id: int, label: str) -> None:
        """A new run: earlier curves thin out, a new curve starts."""
        if run_id in self.runs:
            return
        pg = _pg()
        self.current = run_id
        pen, brush = self._pen(run_id, True)
        dense = self.plot.plot([], [], pen=pen, symbol="o", symbolSize=5, symbolBrush=brush, symbolPen=None,
                               name=f"run {run_id}: {label}")
        sampled = self.plot.plot([], [], pen=pg.mkPen(pen.color(), width=pen.widthF(), style=Qt.PenStyle.DashLine),
                                 symbol="o", symbolSize=6, symbolBrush=None, symbolPen=pg.mkPen(pen.color()))
        self.runs[run_id] = {"label": label, "rows": [], "curve": dense, "sampled": sampled, "cqc": None}
        for rid, r in self.runs.items():
            if rid != run_id:
                p, _ = self._pen(rid, False)
                r["curve"].setPen(p)
                r["curve"].setSymbolSize(3)
                r["sampled"].setPen(pg.mkPen(p.color(), width=p.widthF(), style=Qt.PenStyle.DashLine))
                r["sampled"].setSymbolSize(3)
        self.caption.setText(f"Run {run_id}: {label}")

    def add_point(self, run_id: int, row: dict[str, Any]) -> None:
        """Append one step's metrics to its run's curve."""
        if run_id not in self.runs:
            self.begin_run(run_id, str(row.get("label", "")))
        r = self.runs[run_id]
        r["rows"].append(dict(row))
        self._redraw_all() if self.metric_key == "auto" else self._redraw(run_id)
        key = self.shown_metric
        value = metric_value(row, key)
        shown = f"{value:.4g}" if math.isfinite(value) else "n/a"
        where = " (on the samples)" if key in SAMPLED_METRICS and row.get("energy_sampled") else ""
        self.caption.setText(
            f"Run {run_id}: {r['label']} · step {row['step']} · k = {row['k']} · "
            f"{dict(METRICS)[key].lower()} {shown}{where}")

    def _xy(self, rows: list[dict[str, Any]], sampled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
        m = self.shown_metric
        if sampled is not None and m in SAMPLED_METRICS:
            rows = [r for r in rows if bool(r.get("energy_sampled", False)) == sampled]
        elif sampled:
            rows = []
        x = np.array([float(r["k"] if self.x_key == "k" else r["step"]) for r in rows])
        y = np.array([metric_value(r, m) for r in rows])
        ok = np.isfinite(y)
        return x[ok], y[ok]

    def _redraw(self, run_id: int) -> None:
        r = self.runs[run_id]
        r["curve"].setData(*self._xy(r["rows"], sampled=False))
        r["sampled"].setData(*self._xy(r["rows"], sampled=True))
        self._fit_y()

    def _fit_y(self) -> None:
        """Fractions (confidence, coverage) get a y-range at least :data:`FRACTION_MIN_SPAN` tall inside
        [0, 1], so changes in the fourth decimal do not fill the plot like a trend; others autoscale."""
        ys = [self.series(rid)[name][1] for rid in self.runs for name in ("dense", "sampled")]
        y = np.concatenate(ys) if ys else np.zeros(0)
        if self.shown_metric not in FRACTIONS or not len(y) or np.ptp(y) >= FRACTION_MIN_SPAN:
            self.plot.enableAutoRange(axis="y")
            return
        lo = float(np.clip((y.min() + y.max() - FRACTION_MIN_SPAN) / 2, 0.0, 1.0 - FRACTION_MIN_SPAN))
        self.plot.setYRange(lo, lo + FRACTION_MIN_SPAN, padding=0.02)

    def _redraw_all(self) -> None:
        self._update_axes()
        for rid in self.runs:
            self._redraw(rid)

    def point_count(self, run_id: int | None = None) -> int:
        """Points drawn for a run (default: the current one)."""
        rid = self.current if run_id is None else run_id
        if rid not in self.runs:
            return 0
        n = 0
        for key in ("curve", "sampled"):
            x, _ = self.runs[rid][key].getData()
            n += 0 if x is None else len(x)
        return n

    def series(self, run_id: int | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The drawn points of a run (default: the current one): ``{"dense": (x, y), "sampled": (x, y)}``."""
        rid = self.current if run_id is None else run_id
        out = {}
        for name, key in (("dense", "curve"), ("sampled", "sampled")):
            x, y = self.runs[rid][key].getData()
            out[name] = (np.zeros(0) if x is None else np.asarray(x), np.zeros(0) if y is None else np.asarray(y))
        return out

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
            self.plot.removeItem(r["sampled"])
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
            self.plot.removeItem(r["sampled"])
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
        from corrkit.metrics import runs_of

        for rid, rs in runs_of(rows).items():
            rid = int(rid)
            if rid in self.runs:
                continue
            self.begin_run(rid, str(rs[0].get("label", "")) + " (saved)")
            for row in rs:
                self.runs[rid]["rows"].append(dict(row))
        self._redraw_all()  # the axis too: Auto resolves to what the saved rows hold
