"""How the two shapes are coloured, the error values behind the error colours, and the legend (plain Python).

:class:`Colouring` follows the session model: in *correspondence* mode the source shows its
position colours (:func:`corrkit.export.position_colors`) and every target vertex the colour of its
matched source vertex; in *error* mode the target shows the geodesic error of the displayed map
against the ground truth; in *confidence* mode the target shows how reliable the map is at each
vertex without ground truth (:mod:`corrkit.confidence`, from :class:`~.correction.Correction`:
pale where reliable, dark red where not, the error scale's colours so that both read alike);
*plain* shows neutral grey. Modes are declared once in :data:`MODES` (menus and the autosave use
the keys), so a new mode is one entry there plus its colours.

Error values are cached per (map, ground truth). They come from a run's worker when it computed
them for every ground-truth row, else from a task started here. The mean is over the ground-truth
rows, as :func:`corrkit.evaluation.mean_geodesic_error` and the FAUST protocol define it.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from psygnal import Signal, SignalGroup

from corrkit.errors import CorrkitError

from . import colors as _colors
from .model import SessionModel
from .tasks import TaskRunner

#: The errors of this many maps are kept (an undo or redo brings its map's error colours back at once).
KEEP_ERRORS = 8


class ColorMode(NamedTuple):
    """A colouring the user can choose: its key, menu text, and whether it needs ground truth or a map."""

    key: str
    text: str
    needs_ground_truth: bool = False
    needs_map: bool = False


MODES = (
    ColorMode("correspondence", "&Correspondence colours"),
    ColorMode("confidence", "C&onfidence colours", needs_map=True),
    ColorMode("error", "&Error colours", needs_ground_truth=True),
    ColorMode("plain", "&Plain"),
)
MODE_KEYS = tuple(m.key for m in MODES)


class Legend(NamedTuple):
    """What the legend strip shows: ``kind`` (correspondence, error or text), words, and the error scale's top."""

    kind: str
    text: str
    vmax: float = 0.0


@dataclass
class ErrorValues:
    """Geodesic errors of one map against one ground truth, ready to colour the target."""

    key: tuple  # (id(map), id(ground truth))
    errors: np.ndarray  # one value per ground-truth row
    per_vertex: np.ndarray  # (n_target,): a row's value spread to vertices without ground truth
    colors: np.ndarray
    vmax: float

    @property
    def mean(self) -> float:
        """Mean over the ground-truth rows (those whose target vertex is matched: a partial map's
        ``-1`` rows have no error)."""
        ok = np.isfinite(self.errors)
        return float(np.mean(self.errors[ok])) if ok.any() else float("nan")

    @property
    def count(self) -> int:
        """Number of ground-truth rows with an error."""
        return int(np.isfinite(self.errors).sum())


class ColouringEvents(SignalGroup):
    """``colors``: the views' colours changed; ``legend``: the legend changed; ``mode``: the mode changed."""

    colors = Signal()
    legend = Signal()
    mode = Signal(str)


def spread_index(target_vertices: np.ndarray, gt_target: np.ndarray) -> np.ndarray:
    """For every target vertex, the nearest vertex that has ground truth (itself where it has)."""
    from scipy.spatial import cKDTree

    n = len(target_vertices)
    covered = np.unique(np.asarray(gt_target, dtype=np.int64))
    out = np.arange(n)
    missing = np.setdiff1d(out, covered, assume_unique=True)
    if len(missing):
        _, k = cKDTree(target_vertices[covered]).query(target_vertices[missing])
        out[missing] = covered[k]
    return out


class Colouring:
    """The colour mode and colours of the two views of one session."""

    def __init__(self, model: SessionModel, tasks: TaskRunner):
        self.events = ColouringEvents()
        self.model = model
        self.tasks = tasks
        self.mode = "correspondence"
        self.source_colors: np.ndarray | None = None
        self.errors: ErrorValues | None = None
        self.error_task: int | None = None
        self.source_view_colors: np.ndarray | None = None
        self.target_view_colors: np.ndarray | None = None
        self._spread: tuple[int, np.ndarray] | None = None
        self._pending_key: tuple | None = None
        self._kept: list[tuple[Any, Any, ErrorValues]] = []  # (weakref(map), weakref(gt), values), newest last
        self._task_map: Any = None  # weakref to the map error_task computes the errors of
        #: ``(p2p) -> bool``: True while a re-match computes the errors of ``p2p`` (set by the AppModel).
        self.errors_due = lambda p2p: False
        #: ``(p2p) -> (n,) confidence or None`` and ``() -> None`` to have it computed (set by the AppModel).
        self.confidence_of = lambda p2p: None
        self.request_confidence = lambda: None
        model.events.pair.connect(self._on_pair)
        model.events.map.connect(self.refresh)
        model.events.ground_truth.connect(self.refresh)
        model.events.landmarks.connect(self._emit_legend)
        tasks.events.finished.connect(self._on_task_finished)
        tasks.events.failed.connect(self._on_task_ended)
        tasks.events.cancelled.connect(self._on_task_ended)

    # --- modes --------------------------------------------------------------------------------------
    def available(self, mode: str) -> bool:
        """True when ``mode`` can be shown now."""
        m = self.model
        spec = next((x for x in MODES if x.key == mode), None)
        if spec is None:
            return False
        if spec.needs_map and m.p2p is None:
            return False
        return not spec.needs_ground_truth or (m.gt is not None and m.display_map is not None)

    def set_mode(self, mode: str) -> None:
        """Switch to ``mode``; raises CorrkitError when it cannot be shown (the mode stays)."""
        if mode not in MODE_KEYS:
            raise CorrkitError(f"no colour mode called {mode!r}", fix=f"Choose one of {', '.join(MODE_KEYS)}.")
        if not self.available(mode):
            self.events.mode.emit(self.mode)
            if mode == "confidence":
                raise CorrkitError("confidence colours need a map",
                                   fix="Run the pipeline, or load a map (File > Load map).")
            raise CorrkitError(
                "error colours need a map and ground truth", fix="Load ground truth first (File > Load ground truth)."
            )
        self.mode = mode
        self.events.mode.emit(mode)
        self.refresh()

    def set_source_colors(self, colors: np.ndarray | None) -> None:
        """The position colours of the source (None until the views hold the shapes)."""
        self.source_colors = None if colors is None else np.asarray(colors, dtype=np.float64)
        self.refresh()

    # --- errors -------------------------------------------------------------------------------------
    def _key(self) -> tuple:
        return (id(self.model.display_map), id(self.model.gt))

    def error_values(self, p2p: np.ndarray, errors: np.ndarray) -> ErrorValues:
        """Error values of map ``p2p`` from its errors at every ground-truth row."""
        m = self.model
        gt = m.gt
        if self._spread is None or self._spread[0] != id(gt):
            self._spread = (id(gt), spread_index(m.target.vertices, gt.target))
        return make_error_values((id(p2p), id(gt)), errors, gt.target, m.target.n_vertices, self._spread[1])

    def provide_errors(self, p2p: np.ndarray, errors: np.ndarray) -> None:
        """Errors of map ``p2p`` at every ground-truth row, computed elsewhere (a run's or a re-match's worker)."""
        if self.model.gt is None or len(errors) != self.model.gt.n_rows:
            return
        self.errors = self.error_values(p2p, errors)
        self._keep(p2p, self.errors)

    def _keep(self, p2p: np.ndarray, values: ErrorValues) -> None:
        """Remember the errors of the last :data:`KEEP_ERRORS` maps (an undo shows its map's at once)."""
        gt = self.model.gt
        kept = [(m, g, v) for m, g, v in self._kept
                if m() is not None and g() is not None and not (m() is p2p and g() is gt)]
        self._kept = [*kept[-(KEEP_ERRORS - 1):], (weakref.ref(p2p), weakref.ref(gt), values)]

    def _recall(self) -> ErrorValues | None:
        """The kept errors of the map shown against the ground truth loaded (None: not computed)."""
        dm, gt = self.model.display_map, self.model.gt
        if dm is None or gt is None:
            return None
        return next((v for ref, g, v in reversed(self._kept) if ref() is dm and g() is gt), None)

    def _start_error_task(self, key: tuple) -> None:
        m = self.model
        src, p2p, gt = m.source, m.display_map, m.gt
        if self._spread is None or self._spread[0] != id(gt):
            self._spread = (id(gt), spread_index(m.target.vertices, gt.target))
        spread, n_target = self._spread[1], m.target.n_vertices
        self.tasks.cancel(self.error_task)

        def run(ctx):
            from .geodesic import map_errors

            ctx.report("Geodesic errors…", 0.0)
            err = map_errors(src, gt.source, gt.target, p2p, progress=lambda f: ctx.report("Geodesic errors…", f))
            return make_error_values(key, err, gt.target, n_target, spread)

        self.error_task = self.tasks.start(run, "errors")
        self._task_map = weakref.ref(p2p)

    def _on_task_finished(self, task_id: int, result) -> None:
        if task_id != self.error_task:
            return
        self.error_task = None
        p2p = self._task_map() if self._task_map is not None else None
        if p2p is not None and result.key == (id(p2p), id(self.model.gt)):
            self._keep(p2p, result)
        if result.key == self._key():
            self.errors = result
            if self.mode == "error":
                self.refresh()

    def _on_task_ended(self, task_id: int, *_) -> None:
        if task_id == self.error_task:
            self.error_task = None

    def cancel(self) -> None:
        """Stop computing errors; error mode falls back to correspondence colours."""
        if self.error_task is not None:
            self.tasks.cancel(self.error_task)
            self.error_task = None
            if self.mode == "error":
                self.set_mode("correspondence")

    # --- colours and legend -------------------------------------------------------------------------
    def refresh(self) -> None:
        """Recompute the views' colours (starting an error task when needed) and the legend."""
        m = self.model
        self.errors = self._recall()  # (by weakrefs: a recycled id never brings another map's errors)
        if m.has_pair and self.source_colors is not None:
            if self.mode in ("error", "confidence") and not self.available(self.mode):
                self.mode = "correspondence"
                self.events.mode.emit(self.mode)
            neutral_t = np.broadcast_to(_colors.NEUTRAL, (m.target.n_vertices, 3))
            neutral_s = np.broadcast_to(_colors.NEUTRAL, (m.source.n_vertices, 3))
            dm = m.display_map
            if self.mode == "correspondence":
                target = _colors.pull_back(self.source_colors, dm) if dm is not None else neutral_t
                colors = (self.source_colors, target)
            elif self.mode == "plain":
                colors = (neutral_s, neutral_t)
            elif self.mode == "confidence":
                conf = self.confidence_of(m.p2p)
                colors = None if conf is None else (neutral_s, _colors.confidence_colors(conf))
                if conf is None:
                    self.request_confidence()
            elif self.errors is not None:
                colors = (neutral_s, self.errors.colors)
            else:
                colors = None  # (a re-match computing this map's errors gives them: errors_due)
                if not self.errors_due(dm) and (self.error_task is None or self._pending_key != self._key()):
                    self._pending_key = self._key()
                    self._start_error_task(self._pending_key)
            if colors is not None:
                if self.mode != "plain" and dm is not None:  # a partial map's unmatched vertices: grey
                    from corrkit.export import grey_unmatched, grey_where

                    colors = (grey_where(colors[0], m.source_unmatched()), grey_unmatched(colors[1], dm))
                self.source_view_colors, self.target_view_colors = colors
                self.events.colors.emit()
        self._emit_legend()

    def legend(self) -> Legend:
        """What the legend should say now."""
        m = self.model
        lm_note = " Landmarks: named spheres, one colour per pair on both shapes." if m.landmarks else ""
        if not m.has_pair:
            return Legend("text", "No shapes loaded.")
        if self.mode == "correspondence":
            if m.display_map is not None:
                return Legend(
                    "correspondence",
                    "Source coloured by position (principal axes → red, green, blue). Each target point takes "
                    "the colour of its matched source point, so equal colours mean matched. "
                    f"Map: {m.display_map_label}." + _unmatched_note(m.display_map, m.source_unmatched()) + lm_note,
                )
            return Legend(
                "correspondence",
                "Source coloured by position (principal axes → red, green, blue). No map loaded: the "
                "target is grey (File > Load map)." + lm_note,
            )
        if self.mode == "confidence":
            conf = self.confidence_of(m.p2p)
            if conf is None:
                return Legend("text", "Computing the map's confidence…")
            low = float(np.mean(conf < 0.5))
            return Legend(
                "confidence",
                f"Confidence of the map on the target (no ground truth needed): pale = reliable, dark red = "
                f"likely wrong; mean {float(np.mean(conf)):.2f}, {100 * low:.0f}% of the vertices below 0.5. "
                f"Suggest landmark (S) shows where one more pair helps most. Map: {m.display_map_label}.",
            )
        if self.mode == "error":
            if self.errors is None:
                return Legend("text", "Computing geodesic errors…")
            covers = len(np.unique(m.gt.target)) == m.target.n_vertices
            spread = "" if covers else ", spread to the nearest ground-truth point"
            return Legend(
                "error",
                f"Geodesic error on the target, in units of √area of the source (mean {self.errors.mean:.4f} over "
                f"{self.errors.count} ground-truth points{spread}). Map: {m.display_map_label}.",
                self.errors.vmax,
            )
        return Legend("text", "Plain colours." + lm_note)

    def _emit_legend(self) -> None:
        self.events.legend.emit()

    def _on_pair(self) -> None:
        self.source_colors = None  # no colours until the views hold the new meshes
        self.errors = None
        self._kept = []
        self._spread = None
        self.source_view_colors = self.target_view_colors = None


def _unmatched_note(p2p: np.ndarray, source_unmatched: np.ndarray | None) -> str:
    """The legend's words for a partial map's unmatched target vertices and the source vertices no
    target vertex maps to or near ("" when there are none)."""
    n = int((np.asarray(p2p) < 0).sum())
    n_source = 0 if source_unmatched is None else int(np.count_nonzero(source_unmatched))
    if n and n_source:
        return (f" Grey: no counterpart (a partial match): {n} target vertices, and {n_source} source vertices "
                "that no target vertex maps to or near.")
    if n:
        return f" Grey: {n} target vertices with no counterpart (a partial match)."
    if n_source:
        return f" Grey: {n_source} source vertices with no counterpart (no target vertex maps to or near them)."
    return ""


def make_error_values(key: tuple, errors: np.ndarray, gt_target: np.ndarray, n_target: int,
                      spread: np.ndarray) -> ErrorValues:
    """:class:`ErrorValues` from per-row errors: per-vertex means (:func:`corrkit.evaluation.per_vertex_error`)
    spread to the vertices without ground truth through ``spread`` (see :func:`spread_index`)."""
    from corrkit.evaluation import per_vertex_error

    errors = np.asarray(errors, dtype=np.float64)
    per_vertex = per_vertex_error(errors, gt_target, n_target)[spread]
    cols, vmax = _colors.error_colors(per_vertex)
    return ErrorValues(key, errors, per_vertex, cols, vmax)
