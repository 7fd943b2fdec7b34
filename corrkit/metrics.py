"""Per-step metrics of a refinement: one row per step, shared by the app's live plot, the CLI and the exports.

A row (:data:`METRIC_FIELDS`) holds the step's intrinsic measures (refiner energy, coverage,
Dirichlet smoothness) and, with a ground truth, the mean geodesic error from a
:class:`GeodesicErrorEvaluator`. Rows are written and read as CSV (NaN as an empty cell) and drawn
as one PNG per metric.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .maps import RefineState
    from .shape import Shape

#: Columns of the per-step metrics CSV, in order.
METRIC_FIELDS = (
    "run", "label", "step", "k", "k_N", "k_M", "seconds", "energy", "coverage", "smoothness", "mean_error",
)
#: Metrics that can be plotted, with their axis titles.
METRIC_TITLES = {
    "mean_error": "mean geodesic error (units of sqrt(area) of the source)",
    "energy": "refiner energy (Eq. 6 for IFM/MWP; lower is better)",
    "coverage": "coverage of the source (fraction of vertices hit)",
    "smoothness": "Dirichlet smoothness (1 = isometric, higher = rougher)",
}


def kept_ground_truth(gt_source: np.ndarray, gt_target: np.ndarray, source: Shape,
                      target: Shape) -> tuple[np.ndarray, np.ndarray]:
    """Aligned 0-based *file* ground truth ``(gt_source, gt_target)`` as cleaned indices for an evaluator.

    Lines with a vertex dropped with its piece (``Shape.removed``: a dropped target vertex is ``-1`` in
    the map file, a dropped source vertex could never be matched) are left out, as the final error of
    ``corrkit match`` leaves them out (:func:`corrkit.ground_truth.measurable_lines`; ``file_to_clean``
    would stand the nearest kept vertex in).
    """
    from .ground_truth import measurable_lines

    gs, gt = np.asarray(gt_source, dtype=np.int64), np.asarray(gt_target, dtype=np.int64)
    kept = measurable_lines(gs, gt, source, target)
    return source.file_to_clean[gs[kept]], target.file_to_clean[gt[kept]]


class GeodesicErrorEvaluator:
    """Mean geodesic error of many maps against one ground truth, cheap after construction.

    ``gt_source``/``gt_target`` are aligned cleaned indices (line k: ``gt_source[k]`` on M is
    ``gt_target[k]`` on N). Heat-method distance rows from the ground-truth source vertices are
    computed once (at most ``max_sources`` of them: lines are subsampled evenly beyond that, and
    :attr:`lines` says which are used); each call is then a table look-up. Errors are in units of
    ``sqrt(area(M))`` (:func:`corrkit.evaluation.geodesic_errors`).
    """

    def __init__(self, source, gt_source: np.ndarray, gt_target: np.ndarray, max_sources: int = 2000):
        from .geodesics import geodesic_solver

        gt_source = np.asarray(gt_source, dtype=np.int64)
        gt_target = np.asarray(gt_target, dtype=np.int64)
        lines = np.arange(len(gt_source))
        uniq = np.unique(gt_source)
        if len(uniq) > max_sources:
            keep = set(uniq[np.linspace(0, len(uniq) - 1, max_sources).round().astype(np.int64)].tolist())
            lines = np.array([k for k in lines if int(gt_source[k]) in keep], dtype=np.int64)
        self.lines = lines
        self.gt_source, self.gt_target = gt_source[lines], gt_target[lines]
        self.rows_of, self._row = np.unique(self.gt_source, return_inverse=True)
        self.distances = geodesic_solver(source).distances(self.rows_of).astype(np.float32)
        self.scale = 1.0 / math.sqrt(float(source.area))

    def errors(self, p2p: np.ndarray) -> np.ndarray:
        """Per-line errors ``(len(lines),)`` of a cleaned map ``p2p`` (target -> source)."""
        matched = np.asarray(p2p, dtype=np.int64)[self.gt_target]
        out = self.distances[self._row, np.maximum(matched, 0)].astype(np.float64) * self.scale
        return np.where(matched >= 0, out, np.nan)  # no counterpart: no error

    def mean(self, p2p: np.ndarray) -> float:
        """Mean of :meth:`errors` over the lines whose target vertex is matched (NaN if none is)."""
        err = self.errors(p2p)
        return float(np.nanmean(err)) if np.isfinite(err).any() else float("nan")


def step_metrics(state: RefineState, p2p: np.ndarray | None, source: Shape, target: Shape,
                 evaluator: GeodesicErrorEvaluator | None = None, run: int = 1, label: str = "") -> dict[str, Any]:
    """One row of the metrics table for a :class:`~corrkit.maps.RefineState` and its dense map.

    Intrinsic measures (energy, coverage, Dirichlet smoothness) always; the mean geodesic error
    with ``evaluator`` (ground truth). ``p2p`` None leaves the map measures NaN.
    """
    from .evaluation import coverage, map_smoothness

    kN, kM = (int(s) for s in np.shape(state.C)) if state.C is not None else (state.k, state.k)
    row: dict[str, Any] = {
        "run": int(run), "label": label, "step": int(state.step), "k": int(state.k),
        "k_N": int(state.info.get("k_N", kN)), "k_M": int(state.info.get("k_M", kM)),
        "seconds": float(state.seconds), "energy": float(state.energy),
        "coverage": float("nan"), "smoothness": float("nan"), "mean_error": float("nan"),
    }
    if p2p is not None:
        row["coverage"] = coverage(p2p, source.n_vertices)
        row["smoothness"] = map_smoothness(p2p, source, target)
        if evaluator is not None:
            row["mean_error"] = evaluator.mean(p2p)
    return row


def write_metrics_csv(path: str | os.PathLike, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write metric rows (keys of :data:`METRIC_FIELDS`) as CSV; NaN is written as an empty cell."""
    from .atomicio import atomic_write

    path = Path(path)
    with atomic_write(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(METRIC_FIELDS), extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: _csv_value(row.get(k)) for k in METRIC_FIELDS})
    return path


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return "" if v is None else v


def read_metrics_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Read a metrics CSV back (numbers as int/float, empty cells as NaN)."""
    import io

    from .export import ExportError
    from .inputs import read_input_text

    out = []
    with io.StringIO(read_input_text(path, "metrics file", ExportError), newline="") as fh:
        for row in csv.DictReader(fh):
            r: dict[str, Any] = {}
            for k, v in row.items():
                if k == "label":
                    r[k] = v
                elif k in ("run", "step", "k", "k_N", "k_M"):
                    r[k] = int(v) if v else -1
                else:
                    r[k] = float(v) if v else float("nan")
            out.append(r)
    return out


def runs_of(rows: Sequence[Mapping[str, Any]]) -> dict[int, list[Mapping[str, Any]]]:
    """Rows grouped by run number, each group in step order."""
    runs: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        runs.setdefault(int(r["run"]), []).append(r)
    return {k: sorted(v, key=lambda r: int(r["step"])) for k, v in sorted(runs.items())}


def write_metric_plots(folder: str | os.PathLike, rows: Sequence[Mapping[str, Any]], prefix: str,
                       x: str = "k") -> list[Path]:
    """One PNG per metric with data: one curve per run against ``x`` (k or step).

    Draws on a :class:`matplotlib.figure.Figure` with the Agg canvas, so the caller's matplotlib
    backend is left alone. Raises :class:`ExportError` when matplotlib is not installed.
    """
    try:
        from matplotlib.figure import Figure
    except ImportError:
        from .export import ExportError

        raise ExportError("plots need matplotlib", fix="Install it: pip install matplotlib.") from None
    from .atomicio import atomic_path, make_folder

    folder = make_folder(folder, "export folder")
    runs = runs_of(rows)
    out = []
    for metric, title in METRIC_TITLES.items():
        if not any(math.isfinite(float(r.get(metric, float("nan")))) for r in rows):
            continue
        fig = Figure(figsize=(6.4, 4.0), dpi=100)
        ax = fig.subplots()
        for run, rs in runs.items():
            xs = [int(r[x]) if x == "k" else int(r["step"]) for r in rs]
            ys = [float(r.get(metric, float("nan"))) for r in rs]
            ax.plot(xs, ys, marker="o", markersize=3, label=f"run {run}: {rs[0].get('label') or ''}".strip(": "))
        ax.set_xlabel("basis size k" if x == "k" else "iteration")
        ax.set_ylabel(metric.replace("_", " "))
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        p = folder / f"{prefix}_{metric}.png"
        with atomic_path(p) as tmp:  # a temporary name with the extension, renamed on success
            fig.savefig(tmp, format="png")
        out.append(p)
    return out


def plots_available() -> bool:
    """True when matplotlib can be imported (the metric plots need it; everything else does not)."""
    try:
        import matplotlib.figure  # noqa: F401
    except ImportError:
        return False
    return True
