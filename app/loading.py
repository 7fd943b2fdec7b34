"""Loading a pair and the files that go with it, off the UI thread (plain Python).

:class:`Loader` reads meshes, map, ground truth and landmarks on a worker (:func:`load_pair`) and
applies the result to the session model in a fixed order; the current session stays until a load
succeeds. It announces ``events.replacing`` (the old session is about to go), ``events.shapes``
(the new shapes are in the model, before map and landmarks) and ``events.loaded`` (all applied).
After a load it precomputes the eigenbases in a child process (``eigen_k`` pairs, 0: none).
Maps, ground truth and landmarks can also be read later for the loaded pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from psygnal import Signal, SignalGroup

from corrkit.errors import CorrkitError
from corrkit.ground_truth import order_vts
from corrkit.thread_warnings import thread_warnings

from .files import read_ground_truth, read_landmark_files, read_map
from .model import SessionModel
from .tasks import TaskRunner

DEFAULT_EIGEN_K = 100

_PYMESHLAB_READY = False


def warm_up_pymeshlab() -> None:
    """Initialise pymeshlab on the owning thread before any worker thread loads a mesh.

    Measured here: when pymeshlab's first use happens on a worker thread, the process can abort at
    exit inside Mesa or glibc ("malloc_consolidate(): unaligned fastbin chunk detected"); one
    ``MeshSet()`` on the main thread first avoids it.
    """
    global _PYMESHLAB_READY
    if not _PYMESHLAB_READY:
        import pymeshlab

        pymeshlab.MeshSet()
        _PYMESHLAB_READY = True


@dataclass
class LoadRequest:
    """What to open: mesh paths and optional map, ground truth and landmark files.

    ``keep_largest_component`` and ``min_component`` clean both meshes as :meth:`corrkit.shape.Shape.load`
    does (a session records them: its map refers to the meshes cleaned that way).
    """

    source: Path
    target: Path
    map: Path | None = None
    gt: list[Path] = field(default_factory=list)
    landmarks: list[Path] = field(default_factory=list)
    keep_largest_component: bool = False
    min_component: float | None = None


@dataclass
class LoadResult:
    """Everything a load produced off the UI thread."""

    request: LoadRequest
    source: object
    target: object
    p2p: np.ndarray | None
    gt: object
    landmarks: tuple | None
    source_colors: np.ndarray
    warnings: list[str]
    #: Why the landmark file given with the pair was not loaded (None: it was, or none was given).
    landmark_error: str | None = None


def load_pair(req: LoadRequest, ctx) -> LoadResult:
    """The load task (runs on a worker thread)."""
    from corrkit.export import position_colors
    from corrkit.shape import Shape

    cleaning = {"keep_largest_component": req.keep_largest_component, "min_component": req.min_component}
    ctx.report(f"Loading {req.source.name}…", 0.05)
    source = Shape.load(req.source, **cleaning)
    ctx.report(f"Loading {req.target.name}…", 0.4)
    target = Shape.load(req.target, **cleaning)
    p2p = gt = lms = None
    if req.map is not None:
        ctx.report(f"Reading map {req.map.name}…", 0.7)
        p2p = read_map(req.map, source, target)
    if req.gt:
        ctx.report("Reading ground truth…", 0.75)
        req = replace(req, gt=order_vts(req.gt, source, target))  # (dropped files come in any order)
        gt = read_ground_truth(req.gt, source, target)
    landmark_error = None
    if req.landmarks:
        ctx.report("Reading landmarks…", 0.8)
        try:
            lms = read_landmark_files(req.landmarks, source, target)
        except CorrkitError as exc:  # the meshes stay: the user can load a corrected file from the menu
            landmark_error = str(exc)
            req = replace(req, landmarks=[])  # the pair is open as without a landmark file
    ctx.report("Preparing views…", 0.9)
    colors = position_colors(source.vertices)
    source.mean_edge_length  # noqa: B018 - warm the cache off the UI thread
    for shape in (source, target):
        if shape.is_point_cloud:  # the views draw a cloud with its normals: an oriented PCA, seconds at 5k
            shape.normals  # noqa: B018
    return LoadResult(req, source, target, p2p, gt, lms, colors, ctx.warnings, landmark_error)


def load_notes(res: LoadResult) -> list[str]:
    """The load's warnings (non-manifold edges, flipped faces, several components, ...), one line each,
    with each mesh named by its file name instead of its full path; then why the landmarks were not loaded."""
    out = []
    for w in res.warnings:
        text = str(w)
        for p in (res.request.source, res.request.target):
            text = text.replace(f"{p}: ", f"{p.name}: ")
        out.append(text)
    if res.landmark_error:
        out.append(f"Landmarks not loaded: {res.landmark_error} The pair is open without them; File > Load "
                   "landmarks reads a corrected file.")
    return out


class LoaderEvents(SignalGroup):
    """Load progress as seen by the views (each on the owning thread)."""

    replacing = Signal()  # a load succeeded; the current session is about to be replaced
    shapes = Signal(object)  # LoadResult: the shapes are in the model, map and landmarks not yet
    loaded = Signal(object)  # LoadResult: everything applied
    eigen_ready = Signal()
    notes = Signal(object)  # list[str]: what the load noticed about the meshes (one list per load)
    message = Signal(str, str)  # level ("info", "warning"), text
    status = Signal(str)


class Loader:
    """Loads pairs and their files into one :class:`SessionModel`."""

    def __init__(self, model: SessionModel, tasks: TaskRunner, eigen_k: int = DEFAULT_EIGEN_K):
        self.events = LoaderEvents()
        self.model = model
        self.tasks = tasks
        self.eigen_k = int(eigen_k)
        self.request: LoadRequest | None = None
        self.gt_paths: list[Path] = []
        self.session_paths: tuple[Path, Path] | None = None  # resolved mesh paths of the loaded pair
        self.load_task: int | None = None
        self.eigen_task: int | None = None
        tasks.events.finished.connect(self._on_finished)
        tasks.events.failed.connect(self._on_ended)
        tasks.events.cancelled.connect(self._on_ended)

    @property
    def loading(self) -> bool:
        """True while a pair is being loaded (until its result is applied or it failed)."""
        return self.load_task is not None

    # --- pairs --------------------------------------------------------------------------------------
    def open_pair(self, source, target, map=None, gt=None, landmarks=None,  # noqa: A002
                  keep_largest_component: bool = False, min_component: float | None = None) -> int:
        """Load a pair off the UI thread; returns the task id. The current session stays until it succeeds.

        ``keep_largest_component``/``min_component``: the meshes' cleaning (:class:`LoadRequest`).
        """
        from functools import partial

        warm_up_pymeshlab()
        req = LoadRequest(
            Path(source),
            Path(target),
            Path(map) if map else None,
            [Path(p) for p in (gt or [])],
            [Path(p) for p in (landmarks or [])],
            bool(keep_largest_component),
            min_component,
        )
        if self.load_task is not None:
            self.tasks.cancel(self.load_task)
        self.tasks.cancel(self.eigen_task)
        self.load_task = self.tasks.start(partial(load_pair, req), "load", capture_warnings=True)
        return self.load_task

    def cancel(self) -> None:
        """Cancel loading and the eigenbasis precomputation."""
        for t in (self.load_task, self.eigen_task):
            self.tasks.cancel(t)
        self.load_task = self.eigen_task = None

    def _apply(self, res: LoadResult) -> None:
        self.events.replacing.emit()
        m = self.model
        m.set_pair(res.source, res.target)
        self.request = res.request
        self.gt_paths = list(res.request.gt)
        self.session_paths = (res.request.source.resolve(), res.request.target.resolve())
        self.events.shapes.emit(res)
        if res.p2p is not None:
            m.set_map(res.p2p, res.request.map.name)
        if res.gt is not None:
            m.set_ground_truth(res.gt)
        if res.landmarks is not None:
            pairs, names, notes = res.landmarks
            m.set_landmarks(pairs, names, undoable=False)
            m.mark_saved(res.request.landmarks[0] if len(res.request.landmarks) == 1 else None)
            if notes:
                self.events.message.emit("info", "; ".join(notes))
        self.events.loaded.emit(res)
        self.events.notes.emit(load_notes(res))
        self.events.status.emit(
            f"Loaded {res.source.name} ({res.source.n_vertices} vertices) and "
            f"{res.target.name} ({res.target.n_vertices} vertices)."
            + (f" Map: {m.display_map_label}." if m.display_map is not None else " No map loaded.")
        )
        if self.eigen_k > 0:
            self.start_eigen()

    def start_eigen(self) -> int:
        """Precompute ``eigen_k`` eigenpairs of both shapes (in a child process, then from the disk cache)."""
        src, tgt, k = self.model.source, self.model.target, self.eigen_k

        def run(ctx):
            from .spectral_worker import ensure_eigenbases

            ctx.report(f"Eigenbases of {src.name} and {tgt.name} (k={k})…", 0.0)
            # in a child process: the solver holds the GIL for seconds (see spectral_worker)
            ensure_eigenbases((src, tgt), k, lambda: ctx.cancelled)
            return (src, tgt)

        self.eigen_task = self.tasks.start(run, "eigen")
        return self.eigen_task

    def _on_finished(self, task_id: int, result) -> None:
        if task_id == self.load_task:
            self.load_task = None
            self._apply(result)
        elif task_id == self.eigen_task:
            self.eigen_task = None
            if result[0] is self.model.source:
                self.events.status.emit("Spectral precomputation done.")
                self.events.eigen_ready.emit()

    def _on_ended(self, task_id: int, *_) -> None:
        if task_id == self.load_task:
            self.load_task = None
        elif task_id == self.eigen_task:
            self.eigen_task = None

    # --- files for the loaded pair ------------------------------------------------------------------
    def _require_pair(self) -> None:
        if not self.model.has_pair:
            raise CorrkitError("no shapes are loaded", fix="Open a pair first (File > Open pair).")

    def load_map(self, path, one_based: bool | None = None) -> None:
        """Read a pointwise map (file vertex order; ``one_based``: its indices start at 1) and show it."""
        self._require_pair()
        p2p = read_map(path, self.model.source, self.model.target, one_based)
        self.model.set_map(p2p, Path(path).name)
        self.events.status.emit(f"Map {Path(path).name} loaded{' (read as 1-based)' if one_based else ''}.")

    def load_ground_truth(self, paths) -> None:
        """Read ground truth (one map file, or source and target ``.vts`` files in either order)."""
        self._require_pair()
        paths = order_vts(paths, self.model.source, self.model.target)  # (a dialog or a drop gives no order)
        gt = read_ground_truth(paths, self.model.source, self.model.target)
        self.gt_paths = list(paths)
        self.model.set_ground_truth(gt)
        self.events.status.emit(f"Ground truth {gt.label} loaded ({gt.n_rows} points).")

    def load_landmarks(self, paths, one_based: bool = False) -> None:
        """Replace the landmarks by those in a pair file (``one_based``: 1-based) or two ``.pp`` files (undoable)."""
        self._require_pair()
        paths = [Path(p) for p in paths]
        with thread_warnings() as caught:  # this thread's alone (a re-match may be warning beside it)
            pairs, names, notes = read_landmark_files(paths, self.model.source, self.model.target, one_based)
        self.model.set_landmarks(pairs, names, text=f"load landmarks from {paths[0].name}")
        self.model.mark_saved(paths[0] if len(paths) == 1 else None, one_based=one_based)
        for text in caught:
            self.events.message.emit("warning", text)
        base = " (read as 1-based)" if one_based else ""
        self.events.status.emit(f"{len(pairs)} landmarks loaded{base}." + (" " + "; ".join(notes) if notes else ""))

    def start_dir(self) -> str:
        """Folder of the loaded source mesh ("" without one): where file dialogs start."""
        s = self.model.source
        return str(s.path.parent) if s is not None and s.path else ""
