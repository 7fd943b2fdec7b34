"""The tasks of a batch run, executed on Dask workers (see :mod:`corrkit.batch`).

Three kinds of task, each a plain function of picklable arguments:

- :func:`prepare_shape`: load and clean one mesh, its Laplacian and eigenbasis. Run once per shape;
  its :class:`PreparedShape` stays in the cluster's memory and is handed to every pair that uses it.
- :func:`source_distances`: the all-pairs geodesic distances of a shape that is the source of an
  evaluated pair (the ground-truth error needs them; computed once per source shape).
- :func:`match_pair`: initial map, refinement, metrics and the optional exports of one pair, through
  :func:`corrkit.pipeline.run_match` exactly as ``corrkit match`` runs it.

Every task runs inside corrkit's thread budget (:func:`corrkit.threads.thread_budget`), so workers never
oversubscribe the cores, and collects its warnings with :func:`corrkit.thread_warnings.thread_warnings`
(a worker may run several tasks at once on its threads: each keeps its own). Imports are local: a worker
unpickles these functions by reference.
"""

from __future__ import annotations

import copy
import os
import shutil
import socket
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class PreparedShape:
    """A loaded, cleaned shape with its Laplacian and eigenbasis cached, and what it cost."""

    shape: Any  # corrkit.shape.Shape
    timings: dict[str, float]
    warnings: list[str]
    worker: str
    k: int


@dataclass
class PairJob:
    """Everything a pair task needs besides its two shapes (plain data, built by the client).

    ``landmarks`` are ``(l, 2)`` 0-based *file* indices ``[source, target]`` (``landmarks_one_based``: the
    file held them 1-based, which the messages quote). ``gt`` holds aligned
    0-based file indices ``(gt_source (k,), gt_target (k,))``: line k of the target corresponds to
    line k of the source; ``gt_paths`` the file they came from (a map) or the source's and the target's
    ``.vts`` files. ``export_dir`` is the folder the exports go to (None: no exports).
    """

    source: str
    target: str
    init: str
    init_params: dict[str, Any]
    refine: str
    refine_params: dict[str, Any]
    threads: int | None
    landmarks: np.ndarray | None = None
    landmarks_path: str | None = None
    gt: tuple[np.ndarray, np.ndarray] | None = None
    gt_paths: tuple[str, ...] = ()
    gt_problem: str | None = None
    export_dir: str | None = None
    one_based: bool = False
    keep_largest: bool = False
    landmarks_one_based: bool = False
    min_component: float | None = None  # None: Shape.load's default
    cloud_normals: str | None = None  # None: corrkit.cloud_normals.DEFAULT_CLOUD_NORMALS

    @property
    def cleaning(self) -> dict[str, Any]:
        """The component settings both meshes are loaded with (``Shape.load`` keywords)."""
        return {"keep_largest_component": self.keep_largest, "min_component": self.min_component}


@dataclass
class PairOutcome:
    """What a pair task returns: the file-order map and its record."""

    p2p_file: np.ndarray
    source_name: str
    target_name: str
    n_source: int
    n_target: int
    metrics: dict[str, float]
    timings: dict[str, float]
    worker: str
    warnings: list[str] = field(default_factory=list)
    shared_basis: bool = True
    shapes: dict[str, dict[str, Any]] = field(default_factory=dict)
    cloud_normals: str = ""  # which estimated normals the clouds were matched with ("" for meshes)


def shape_report(prepared: PreparedShape) -> dict[str, Any]:
    """What the summary lists about a prepared shape."""
    s = prepared.shape
    return {"worker": prepared.worker, "n_vertices": s.n_vertices, "n_file_vertices": s.n_file_vertices,
            "basis_size": prepared.k, "timings": dict(prepared.timings), "warnings": list(prepared.warnings)}


_setup_done = False
_pinned: int | None = None  # the BLAS limit pinned for this worker process


def worker_name() -> str:
    """The Dask worker's address, or ``host:pid`` outside a worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def task_threads(requested: int | None) -> int:
    """The thread budget of one task: ``requested``, else the worker's cores over its task slots.

    On a worker that runs several tasks at once, the process-wide BLAS limit is also pinned to the budget:
    thread pool limits are process-wide, and one task restoring its limits on exit must not lift them
    under another task that is still running.
    """
    global _pinned
    from .threads import available_cores, set_thread_budget

    try:
        from distributed import get_worker

        slots = int(get_worker().state.nthreads)
    except (ImportError, ValueError, AttributeError):
        slots = 1
    threads = max(1, int(requested)) if requested else max(1, available_cores() // max(1, slots))
    if slots > 1 and _pinned != threads:
        set_thread_budget(threads)
        _pinned = threads
    return threads


def _setup_worker() -> None:
    """Once per worker process: the allocator settings of the CLI (:mod:`corrkit.allocator`)."""
    global _setup_done
    if not _setup_done:
        from .allocator import tune_allocator

        tune_allocator()
        _setup_done = True


def setup_worker_process() -> None:
    """Prepare a worker process, on its main thread (a Dask worker plugin calls this at start).

    pymeshlab must be imported on the main thread first: imported on a task thread, it corrupts the heap
    (glibc aborts the worker with ``malloc_consolidate(): unaligned fastbin chunk detected``, measured in
    4 to 7 runs of 10). Also applies the CLI's allocator settings.
    """
    import scipy.linalg  # noqa: F401 - load scipy's BLAS before pymeshlab's libraries, as in the CLI

    try:
        import pymeshlab  # noqa: F401
    except ImportError:  # the mesh reader reports it when a mesh needs it
        pass
    _setup_worker()


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - dask is the optional batch extra
    WorkerPlugin = object  # type: ignore[misc,assignment]


class CorrkitWorkerPlugin(WorkerPlugin):  # type: ignore[misc,valid-type]
    """Runs :func:`setup_worker_process` on every worker, including those that join or restart later."""

    name = "corrkit-batch"

    def setup(self, worker: Any) -> None:
        """Called by dask when ``worker`` starts (or restarts): prepare its process."""
        setup_worker_process()


def worker_info() -> dict[str, Any]:
    """Facts about this worker process, checked by the client before a run."""
    from . import __version__
    from .threads import available_cores

    return {"corrkit": __version__, "cores": available_cores(), "host": socket.gethostname(), "pid": os.getpid()}


def prepare_shape(path: str, cleaning: dict[str, Any] | bool, k: int, use_cache: bool,
                  threads: int | None) -> PreparedShape:
    """Load and clean ``path`` (as ``corrkit match`` does), then its Laplacian and ``k`` eigenpairs.

    ``cleaning`` holds the ``Shape.load`` component keywords (:attr:`PairJob.cleaning`; a bool is
    ``keep_largest_component`` alone).

    ``use_cache`` False bypasses the on-disk eigenbasis cache (reads and writes). Mesh warnings
    (several components, non-manifold edges) are returned, not printed on the worker.
    """
    from .shape import Shape
    from .thread_warnings import thread_warnings
    from .threads import blas_threads, thread_budget

    _setup_worker()
    timings: dict[str, float] = {}
    with thread_budget(task_threads(threads)), thread_warnings(every_time=True) as caught:
        t = time.perf_counter()
        shape = Shape.load(path, **(cleaning if isinstance(cleaning, dict) else {"keep_largest_component": cleaning}))
        timings["load"] = time.perf_counter() - t
        t = time.perf_counter()
        shape.laplacian  # noqa: B018 - cached property, computed here to time it
        shape.mass  # noqa: B018
        timings["laplacian"] = time.perf_counter() - t
        t = time.perf_counter()
        if k:
            with blas_threads(None):  # the whole budget for the eigensolver, as corrkit match
                shape.eigenbasis(k, use_cache=use_cache)
        timings["eigenbasis"] = time.perf_counter() - t
    notes = sorted(caught)
    return PreparedShape(shape, timings, notes, worker_name(), int(k))


def source_distances(prepared: PreparedShape, use_cache: bool, threads: int | None) -> dict[str, Any]:
    """All-pairs geodesic distances of a source shape, or the reason they cannot be had.

    Never raises: a shape too large for the ``n x n`` matrix leaves its pairs without a ground-truth
    error (with the reason in their records) instead of failing them.
    """
    from .geodesics import all_pairs_geodesics
    from .threads import thread_budget

    _setup_worker()
    t = time.perf_counter()
    try:
        with thread_budget(task_threads(threads)):
            D = all_pairs_geodesics(prepared.shape, use_cache=use_cache)
    except (ValueError, MemoryError, RuntimeError, np.linalg.LinAlgError) as exc:
        return {"distances": None, "problem": f"no geodesic distances on {prepared.shape.name}: {exc}",
                "seconds": time.perf_counter() - t, "worker": worker_name()}
    return {"distances": D, "problem": None, "seconds": time.perf_counter() - t, "worker": worker_name()}


def match_pair_unshared(source_path: str, target_path: str, job: PairJob, k: int, use_cache: bool,
                        evaluate: bool) -> PairOutcome:
    """One pair computing its own per-shape work (the baseline the shared task graph is measured against)."""
    t = time.perf_counter()
    source = prepare_shape(source_path, job.cleaning, k, use_cache, job.threads)
    target = prepare_shape(target_path, job.cleaning, k, use_cache, job.threads)
    distances = source_distances(source, use_cache, job.threads) if evaluate and job.gt is not None else None
    prep = time.perf_counter() - t
    outcome = match_pair(source, target, job, distances)
    for stage in ("load", "laplacian", "eigenbasis"):
        outcome.timings[stage] = source.timings[stage] + target.timings[stage]
    if distances is not None:
        outcome.timings["geodesics"] = distances["seconds"]
    outcome.timings["pair"] += prep
    return outcome


def match_pair(source: PreparedShape, target: PreparedShape, job: PairJob,
               distances: dict[str, Any] | None = None) -> PairOutcome:
    """Match one pair as ``corrkit match`` would; metrics, the ground-truth error and exports.

    The shapes are shallow-copied first: a refiner that enlarges a basis or caches a property does so on
    its own copy, so one pair can never change what another pair on this worker sees.
    """
    from .landmarks import cleaned_landmarks
    from .mapio import p2p_to_file_order
    from .pipeline import run_match
    from .thread_warnings import thread_warnings
    from .threads import thread_budget

    _setup_worker()
    t_pair = time.perf_counter()
    src, tgt = copy.copy(source.shape), copy.copy(target.shape)
    notes: list[str] = []
    threads = task_threads(job.threads)
    with thread_budget(threads), thread_warnings(every_time=True) as caught:
        landmarks = None
        if job.landmarks is not None:
            landmarks, _ = cleaned_landmarks(job.landmarks, src, tgt, job.landmarks_path, job.landmarks_one_based)
        gt_clean, problem = _ground_truth(job, src, tgt)
        if problem:
            notes.append(problem)
        exporter = _StepMetrics(src, tgt, gt_clean, job) if job.export_dir else None
        result = run_match(src, tgt, landmarks, job.init, job.init_params, job.refine, job.refine_params,
                           on_step=exporter.add if exporter else None, threads=threads,
                           cloud_normals=job.cloud_normals)
        timings = {k: v for k, v in result.timings.items() if k not in ("laplacian", "eigenbasis")}
        if exporter:
            timings["refinement"] -= exporter.seconds
        descriptors = (result.init.info.get("timings") or {}).get("descriptors")
        if descriptors is not None:
            timings["descriptors"] = float(descriptors)
        p2p_file = p2p_to_file_order(result.p2p, src, tgt)
        t = time.perf_counter()
        metrics = _metrics(result.p2p, p2p_file, src, tgt, job, gt_clean, distances, notes)
        timings["evaluation"] = time.perf_counter() - t
        if job.export_dir:
            t = time.perf_counter()
            _export(result, job, exporter.rows)
            timings["export"] = time.perf_counter() - t
    notes += sorted(caught)
    shared = src._eig is source.shape._eig and tgt._eig is target.shape._eig
    if not shared:
        notes.append("the refiner needed a larger eigenbasis than the shared one and computed it in the pair task")
    timings["pair"] = time.perf_counter() - t_pair
    shapes = {prepared.shape.name: shape_report(prepared) for prepared in (source, target)}
    if distances is not None:
        shapes[source.shape.name]["timings"]["geodesics"] = distances["seconds"]
    return PairOutcome(np.asarray(p2p_file, dtype=np.int64), src.name, tgt.name, src.n_file_vertices,
                       tgt.n_file_vertices, metrics, timings, worker_name(), notes, shared, shapes,
                       result.cloud_normals)


def _ground_truth(job: PairJob, src, tgt) -> tuple[tuple[np.ndarray, np.ndarray] | None, str | None]:
    """The job's ground truth in cleaned indices, or the reason it is unusable."""
    if job.gt_problem:
        return None, job.gt_problem
    if job.gt is None:
        return None, None
    from .errors import MapError
    from .ground_truth import check_rows_fit

    gs, gt = (np.asarray(a, dtype=np.int64) for a in job.gt)
    paths = tuple(job.gt_paths) or ("ground truth",)
    try:
        check_rows_fit(gs, gt, src, tgt, paths[0], paths[-1])
    except MapError as exc:
        return None, f"{exc} No ground-truth error for this pair."
    return (src.file_to_clean[gs], tgt.file_to_clean[gt]), None


def _metrics(p2p, p2p_file, src, tgt, job: PairJob, gt_clean, distances, notes: list[str]) -> dict[str, float]:
    """Map measures needing no ground truth, and the ground-truth error as ``corrkit match`` prints it."""
    from .evaluation import bijectivity, coverage, geodesic_errors, map_smoothness

    # unmatched: the map file's -1 lines (a partial source, a dropped target piece), as corrkit match counts them
    out = {"coverage": coverage(p2p, src.n_vertices), "bijectivity": bijectivity(p2p, src.n_vertices),
           "smoothness": map_smoothness(p2p, src, tgt), "unmatched": int((p2p_file < 0).sum())}
    if gt_clean is None:
        return out
    from .ground_truth import measurable_lines

    gs_file, gt_file = (np.asarray(a, dtype=np.int64) for a in job.gt)
    # as corrkit match: lines whose target has no match (a partial map, a dropped piece) or whose source
    # vertex was dropped with its piece are left out of the error and of the exact matches
    unmatched = p2p_file[gt_file] < 0
    dropped = ~measurable_lines(gs_file, gt_file, src, tgt) & ~unmatched
    measured = ~unmatched & ~dropped
    if unmatched.any():
        notes.append(f"{int(unmatched.sum())} of the {len(gt_file)} ground-truth target vertices have no match in "
                     "the map and are left out of the error")
    if dropped.any():
        notes.append(f"{int(dropped.sum())} of the {len(gt_file)} ground-truth lines have their source vertex in "
                     "a dropped piece and are left out of the error")
    if not measured.any():
        return out
    out["exact_matches"] = float(np.mean(p2p_file[gt_file[measured]] == gs_file[measured]))
    if distances is None:
        return out
    if distances.get("distances") is None:
        notes.append(distances.get("problem") or "no geodesic distances")
        return out
    err = geodesic_errors(p2p, gt_clean[0][measured], gt_clean[1][measured], distances=distances["distances"],
                          area=src.area)
    finite = np.isfinite(err)  # a source vertex on another connected component has no distance
    if not finite.all():
        notes.append(f"{int((~finite).sum())} ground-truth lines have no finite geodesic error and are left out")
        lines = np.flatnonzero(measured)[finite]
        out["exact_matches"] = float(np.mean(p2p_file[gt_file[lines]] == gs_file[lines])) if len(lines) else 0.0
    if finite.any():
        out["mean_error"] = float(np.mean(err[finite]))
        out["median_error"] = float(np.median(err[finite]))
    return out


class _StepMetrics:
    """Per-step metric rows for ``--export`` (the table ``corrkit match --export`` writes)."""

    def __init__(self, src, tgt, gt_clean, job: PairJob):
        self.src, self.tgt, self.label = src, tgt, job.refine
        self.rows: list[dict[str, Any]] = []
        self.seconds = 0.0
        self.evaluator = None
        if gt_clean is not None:
            from .metrics import GeodesicErrorEvaluator, kept_ground_truth

            # job.gt (file indices) without the dropped target piece's lines, like the pair's final error
            self.evaluator = GeodesicErrorEvaluator(src, *kept_ground_truth(job.gt[0], job.gt[1], src, tgt))

    def add(self, state) -> None:
        from .metrics import step_metrics

        t = time.perf_counter()
        self.rows.append(step_metrics(state, state.p2p_or_none, self.src, self.tgt, self.evaluator, run=1,
                                      label=self.label))
        self.seconds += time.perf_counter() - t


def _export(result, job: PairJob, metrics: list[dict[str, Any]]) -> None:
    """Every exporter into ``job.export_dir``, built in a temporary folder and swapped in whole."""
    from .cloud_normals import check_cloud_normals
    from .export import bundle_from_match, run_exporters

    final = Path(job.export_dir)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.", suffix=".tmp"))
    old: Path | None = None  # the previous exports, moved aside while the new ones are swapped in
    try:
        bundle = bundle_from_match(result, job.landmarks, [], job.init, job.init_params, job.refine,
                                   job.refine_params, metrics, ground_truth=job.gt_paths,
                                   keep_largest_component=job.keep_largest, min_component=job.min_component,
                                   cloud_normals=check_cloud_normals(job.cloud_normals))
        run_exporters(bundle, tmp, params={"maps": {"one_based": job.one_based}})
        if final.exists():
            old = final.parent / f".{final.name}.{os.getpid()}.old.tmp"
            os.replace(final, old)
        os.replace(tmp, final)
    except BaseException:
        if old is not None and not final.exists():  # the swap failed half-way: the previous exports come back
            back, old = old, None  # (kept, not deleted below, should even this fail)
            os.replace(back, final)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if old is not None:  # (a stale-temp sweep of the next run would delete it, the exports with it)
            shutil.rmtree(old, ignore_errors=True)
