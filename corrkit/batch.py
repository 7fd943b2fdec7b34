"""Batch matching of a shape collection, on this machine or a Dask cluster (``corrkit batch``).

The work is a Dask task graph, not a loop:

- one ``shape`` task per shape: load and clean the mesh, its Laplacian and eigenbasis
  (:func:`corrkit.batch_tasks.prepare_shape`), kept in the cluster's memory while pairs need it;
- one ``geodesics`` task per source shape of an evaluated pair (the all-pairs distances the
  ground-truth error needs);
- one ``pair`` task per pair, depending on its two shapes (:func:`corrkit.batch_tasks.match_pair`).

The client writes each pair's map as soon as it arrives (``DIR/SOURCE__TARGET.txt``, ``corrkit
match``'s format, atomically), then the pair's record, so an interrupted batch resumes where it stopped.
A failed shape or pair goes into the summary with a one-line message and every other pair completes;
a pair whose worker dies is re-run by the scheduler (up to ``distributed.scheduler.allowed-failures``).

Entry point: :func:`match_collection`; dask and distributed come with the ``corrkit[batch]`` extra.
"""

from __future__ import annotations

import os
import sys
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

from .batch_output import (
    SUMMARY_FORMAT,
    SUMMARY_VERSION,
    check_not_inputs,
    finished_row,
    prepare_out_dir,
    record_path,
    settings_key,
    write_pair,
    write_summary,
)
from .batch_plan import BatchError, Collection, pair_name, plan_pairs, read_collection
from .batch_scheduler import open_scheduler, scheduler_kind
from .batch_tasks import PairJob
from .errors import CorrkitError
from .session import file_sha256

__all__ = ["match_collection", "BatchError", "read_collection", "plan_pairs"]



def match_collection(
    collection: str | os.PathLike | Collection,
    out: str | os.PathLike,
    pairs: str | os.PathLike | Sequence[tuple[str, str]] | None = "all",
    *,
    template: str | None = None,
    init: str = "fmap",
    init_params: Mapping[str, Any] | None = None,
    refine: str = "zoomout",
    refine_params: Mapping[str, Any] | None = None,
    landmarks_dir: str | os.PathLike | None = None,
    landmarks_one_based: bool = False,
    gt_dir: str | os.PathLike | None = None,
    gt_one_based: bool = False,
    evaluate: bool = True,
    export: bool = False,
    one_based: bool = False,
    keep_largest: bool = False,
    min_component: float | None = None,
    cloud_normals: str | None = None,
    scheduler: Any = "processes",
    workers: int | None = None,
    threads_per_worker: int | None = None,
    use_cache: bool = True,
    share_shapes: bool = True,
    force: bool = False,
    dashboard: bool = True,
    progress: bool = True,
    on_pair: Callable[[dict[str, Any]], None] | None = None,
    stop: StopFlag | None = None,
) -> dict[str, Any]:
    """Match the pairs of a collection and return the summary (the content of ``OUT/summary.json``).

    ``collection``: a folder of meshes, a glob, or a text file of mesh paths (:func:`read_collection`).
    ``pairs``: ``"all"`` (unordered pairs in name order, the first as source), a pair-list file, or a list
    of ``(source, target)`` names; ``template`` instead maps every other shape to that one (the template
    is the target). ``landmarks_dir`` holds ``SOURCE__TARGET.txt`` landmark files (a pair without one
    fails); ``gt_dir`` holds ground-truth maps named the same way (else ``corres/NAME.vts`` beside the
    meshes is used when present). ``evaluate`` False skips the geodesic error (the exact-match rate is
    still reported). ``export`` writes every other product into ``OUT/SOURCE__TARGET/``.
    ``cloud_normals``: the estimated normals of point clouds (:mod:`corrkit.cloud_normals`; None: ``choose``).

    ``scheduler``: ``"processes"`` (a local cluster of worker processes, ``workers`` of them, default one
    per ``threads_per_worker`` cores), ``"local"`` (one worker inside this process), a scheduler address
    such as ``tcp://host:8786``, or a ``distributed.Client``. Each task's BLAS and corrkit thread pools are
    capped at ``threads_per_worker``; by default a host's cores are divided among all the task slots of
    the workers on it (one thread per task with the default local cluster). ``use_cache`` False bypasses
    the disk caches (eigenbases, geodesics);
    ``share_shapes`` False makes every pair recompute its shapes (the baseline of the benchmark).
    Finished pairs are skipped unless ``force``. ``on_pair(row)`` sees every finished pair's row.

    ``stop``: a :class:`threading.Event` (anything with ``is_set()``) that stops the batch once set, from a
    signal handler or another thread: no further pair is handled (it is checked after every finished pair
    and every 0.1 s while waiting), the pairs still running are dropped, and the summary of what finished is
    written and returned with ``"interrupted": true``. A caller's own signal handler should set it rather
    than rely on its ``KeyboardInterrupt`` alone: Python swallows an exception raised inside a ``__del__``
    (the Dask client releasing a future), so an interrupt can be lost.
    """
    from . import __version__
    from .pipeline import eigenpairs_needed
    from .registry import registry

    started = time.perf_counter()
    if threads_per_worker is not None and int(threads_per_worker) < 1:  # before any output is written
        raise BatchError(f"--threads-per-worker must be at least 1, got {threads_per_worker}")
    from .cloud_normals import DEFAULT_CLOUD_NORMALS, check_cloud_normals

    cloud_normals = check_cloud_normals(cloud_normals)
    coll = collection if isinstance(collection, Collection) else read_collection(collection)
    planned = plan_pairs(coll, pairs, template)
    reg = registry()
    ispec, rspec = reg.get("initialiser", init), reg.get("refiner", refine)
    ivals, rvals = ispec.resolve(init_params), rspec.resolve(refine_params)
    # exactly what run_match solves for: a basis solved larger and sliced would not be bit-identical
    k = eigenpairs_needed(ispec, ivals, rspec, rvals)
    if not os.fspath(out).strip():
        raise BatchError("the output folder is an empty path", fix="Give a folder for --out.")
    out = Path(out)
    _check_paths(coll, planned, out, pairs, landmarks_dir, gt_dir, export)
    prepare_out_dir(out)

    settings = {"init": init, "init_params": ivals, "refine": refine, "refine_params": rvals, "basis_size": k,
                "keep_largest": keep_largest, "one_based": one_based, "export": export}
    if min_component is not None:  # only when given: the settings keys of earlier batches stay valid
        settings["min_component"] = float(min_component)
    if cloud_normals != DEFAULT_CLOUD_NORMALS:  # likewise (meshes never change with it)
        settings["cloud_normals"] = cloud_normals
    rows: dict[str, dict[str, Any]] = {}
    pending: list[tuple[str, str, str, PairJob, str]] = []
    gt_files = _GroundTruth(coll, gt_dir, gt_one_based)
    for source, target in planned:
        stem = pair_name(source, target)
        row = _new_row(source, target)
        try:
            job, key = _pair_job(coll, source, target, stem, settings, landmarks_dir,
                                 landmarks_one_based, gt_files, out if export else None)
        except CorrkitError as exc:
            rows[stem] = {**row, "status": "failed", "message": str(exc)}
            continue
        previous = None if force else finished_row(out, stem, key)
        if previous is not None:
            rows[stem] = {**previous, "status": "skipped"}
            continue
        rows[stem] = row
        pending.append((stem, source, target, job, key))

    info: dict[str, Any] = {"kind": scheduler_kind(scheduler)}

    def summarise(interrupted: bool = False) -> dict[str, Any]:
        summary = _summary(run, coll, planned, pairs, template, settings, info, landmarks_dir, gt_dir, evaluate,
                           use_cache, share_shapes, started, interrupted, __version__)
        write_summary(out, summary)
        return summary

    run = _Run(coll, out, rows, pending, k, use_cache, share_shapes, evaluate, one_based, progress, on_pair,
               checkpoint=summarise, stop=stop)
    interrupted = False
    try:
        if pending and not _stopped(stop):
            with open_scheduler(scheduler, workers, threads_per_worker, dashboard) as (client, opened):
                info = opened
                for _, _, _, job, _ in pending:
                    job.threads = info["task_threads"]
                run.execute(client, info)
        interrupted = _stopped(stop) and any(r["status"] == "remaining" for r in rows.values())
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        try:
            summary = summarise(interrupted)
        except OSError:
            if not interrupted and sys.exc_info()[0] is None:
                raise
    return summary


def _check_paths(coll: Collection, planned, out: Path, pairs, landmarks_dir, gt_dir, export: bool) -> None:
    """Refuse outputs that would overwrite an input (the folders of landmarks and ground truth included)."""
    for folder, option in ((landmarks_dir, "--landmarks-dir"), (gt_dir, "--gt-dir")):
        if folder is not None and os.path.realpath(folder) == os.path.realpath(out):
            raise BatchError(f"the output folder is the {option} folder: the maps would overwrite its files",
                             path=out, fix="Write the outputs into another folder (--out).")
    inputs = [s.path for s in coll.shapes.values()] + [s.vts_path for s in coll.shapes.values()]
    if coll.list_file is not None:
        inputs.append(coll.list_file)
    if isinstance(pairs, (str, os.PathLike)) and pairs != "all":
        inputs.append(Path(pairs))
    outputs = [out / "summary.json", out / "summary.csv"]
    for s, t in planned:
        stem = pair_name(s, t)
        outputs += [out / f"{stem}.txt", record_path(out, stem)] + ([out / stem] if export else [])
        for folder in (landmarks_dir, gt_dir):
            if folder is not None:
                inputs.append(Path(folder) / f"{stem}.txt")
    check_not_inputs(outputs, inputs)


class _GroundTruth:
    """Ground truth of pairs: ``GT_DIR/SOURCE__TARGET.txt`` maps, else the collection's ``corres/*.vts``.

    Read with :mod:`corrkit.ground_truth` (its messages); the range checks need the meshes and run in
    the pair task. Each shape's ``.vts`` file is read once (all-pairs batches reuse it).
    """

    def __init__(self, coll: Collection, gt_dir, one_based: bool):
        self.coll, self.gt_dir, self.one_based = coll, Path(gt_dir) if gt_dir else None, one_based
        self._vts: dict[str, Any] = {}

    def _read_vts(self, name: str):
        """The shape's ``.vts`` rows, None without a file; a file that cannot be read is re-raised per pair."""
        if name not in self._vts:
            from .ground_truth import read_vts_rows

            path = self.coll.shapes[name].vts_path
            try:
                self._vts[name] = read_vts_rows(path) if path.is_file() else None
            except CorrkitError as exc:
                self._vts[name] = exc
        found = self._vts[name]
        if isinstance(found, CorrkitError):
            raise found
        return found

    def of(self, source: str, target: str, stem: str) -> tuple[Any, tuple[str, ...], str | None]:
        """``(gt arrays or None, their paths, problem or None)``; a problem never fails the pair."""
        from .ground_truth import pair_vts_rows, read_map_rows

        try:
            if self.gt_dir is not None:
                path = self.gt_dir / f"{stem}.txt"
                if not path.is_file():
                    return None, (), f"no ground-truth file {path}"
                return read_map_rows(path, one_based=self.one_based or None), (str(path),), None
            vs, vt = self._read_vts(source), self._read_vts(target)
            if vs is None or vt is None:
                return None, (), None
            paths = (str(self.coll.shapes[source].vts_path), str(self.coll.shapes[target].vts_path))
            return pair_vts_rows(vs, vt, *paths), paths, None
        except CorrkitError as exc:
            return None, (), str(exc)


def _pair_job(coll: Collection, source: str, target: str, stem: str, settings: Mapping[str, Any], landmarks_dir,
              landmarks_one_based: bool, gt_files: _GroundTruth, export_root: Path | None) -> tuple[PairJob, str]:
    """The pair's job and its settings key; raises CorrkitError when its landmarks are unusable."""
    landmarks = lm_path = lm_hash = None
    if landmarks_dir is not None:
        from .landmarks import read_landmarks

        path = Path(landmarks_dir) / f"{stem}.txt"
        if not path.is_file():
            raise BatchError("no landmark file for this pair", path=path,
                             fix="With --landmarks-dir every pair needs its SOURCE__TARGET.txt file.")
        landmarks, lm_path, lm_hash = read_landmarks(path, one_based=landmarks_one_based), str(path), file_sha256(path)
    gt, gt_paths, gt_problem = gt_files.of(source, target, stem)
    key = settings_key({**settings, "source": coll.shapes[source].fingerprint(),
                        "target": coll.shapes[target].fingerprint(), "landmarks": lm_hash})
    job = PairJob(source, target, settings["init"], dict(settings["init_params"]), settings["refine"],
                  dict(settings["refine_params"]), None, landmarks, lm_path, gt, gt_paths, gt_problem,
                  str(export_root / stem) if export_root is not None else None, settings["one_based"],
                  settings["keep_largest"], landmarks_one_based, settings.get("min_component"),
                  settings.get("cloud_normals"))
    return job, key


def _new_row(source: str, target: str) -> dict[str, Any]:
    return {"source": source, "target": target, "status": "remaining", "map": None, "worker": None,
            "n_source": None, "n_target": None, "metrics": {}, "timings": {}, "warnings": [], "message": ""}


def _one_line(exc: BaseException) -> str:
    """A failure as one line (the message corrkit's CLI would print)."""
    name = type(exc).__name__
    if name == "KilledWorker":
        return ("the worker running it died too often (out of memory, or killed); see the workers' logs, "
                "and raise distributed.scheduler.allowed-failures to retry more")
    if name == "CancelledError":
        return "cancelled (the scheduler lost the task)"
    text = str(exc) if isinstance(exc, CorrkitError) else f"{name}: {exc}"
    text = " ".join(text.split())
    return text if len(text) <= 400 else text[:397] + "..."


class StopFlag(Protocol):
    """What ``match_collection(stop=...)`` takes: a :class:`threading.Event`, or anything with ``is_set()``."""

    def is_set(self) -> bool: ...


def _stopped(stop: StopFlag | None) -> bool:
    return stop is not None and stop.is_set()


def _as_finished(futures: list[Any], stop: StopFlag | None) -> Iterator[Any]:
    """The futures as they finish, until ``stop`` is set (looked at every 0.1 s while none finishes)."""
    from distributed import as_completed

    finished = as_completed(futures)
    while not _stopped(stop) and not finished.is_empty():
        batch = finished.next_batch(block=stop is None)
        if not batch:
            time.sleep(0.1)
        for i, future in enumerate(batch):
            if i and _stopped(stop):
                return
            yield future


class _Run:
    """The state of one batch run: pending pairs, finished rows, per-shape facts, progress."""

    #: Seconds between summary checkpoints during a run (the summary of a long batch stays current).
    CHECKPOINT_SECONDS = 60.0

    def __init__(self, coll, out, rows, pending, k, use_cache, share_shapes, evaluate, one_based, progress, on_pair,
                 checkpoint: Callable[[], Any] | None = None, stop: StopFlag | None = None):
        self.coll, self.out, self.rows, self.pending = coll, out, rows, pending
        self.k, self.use_cache, self.share, self.evaluate = k, use_cache, share_shapes, evaluate
        self.one_based, self.progress, self.on_pair, self.checkpoint = one_based, progress, on_pair, checkpoint
        self.stop = stop
        self.shape_rows: dict[str, dict[str, Any]] = {}
        self.compute_seconds: float | None = None

    def execute(self, client, info: Mapping[str, Any]) -> None:
        """Submit the graph and handle each pair as it finishes (until the stop flag is set)."""
        from .batch_progress import BatchProgress
        from .batch_tasks import match_pair, match_pair_unshared, prepare_shape, source_distances

        token = uuid.uuid4().hex
        uses = Counter(name for _, s, t, _, _ in self.pending for name in (s, t))
        source_uses = Counter(s for _, s, _, job, _ in self.pending if self._evaluated(job))
        shapes: dict[str, Any] = {}
        distances: dict[str, Any] = {}
        futures: dict[Any, tuple[str, str, str, PairJob, str]] = {}
        total = len(self.pending)
        t0 = time.perf_counter()
        for i, item in enumerate(self.pending):
            stem, s, t, job, _ = item
            priority = total - i  # the planned order: shapes are released as their pairs finish
            paths = {n: str(self.coll.shapes[n].path) for n in (s, t)}
            if not self.share:
                fut = client.submit(match_pair_unshared, paths[s], paths[t], job, self.k, self.use_cache,
                                    self._evaluated(job), key=(f"pair-{token}", i), priority=priority, pure=False)
            else:
                for n in (s, t):
                    if n not in shapes:
                        shapes[n] = client.submit(prepare_shape, paths[n], job.cleaning, self.k, self.use_cache,
                                                  job.threads, key=(f"shape-{token}", n), priority=priority,
                                                  pure=False)
                dist = None
                if self._evaluated(job):
                    if s not in distances:
                        distances[s] = client.submit(source_distances, shapes[s], self.use_cache, job.threads,
                                                     key=(f"geodesics-{token}", s), priority=priority, pure=False)
                    dist = distances[s]
                fut = client.submit(match_pair, shapes[s], shapes[t], job, dist, key=(f"pair-{token}", i),
                                    priority=priority, pure=False)
            futures[fut] = item
        bar = BatchProgress(total, self.progress, info.get("dashboard"), skipped=self._count("skipped"),
                            failed_before=self._count("failed"))
        last_checkpoint = time.monotonic()
        try:
            for fut in _as_finished(list(futures), self.stop):
                stem, s, t, job, key = futures.pop(fut)
                row = self._finish(fut, stem, s, t, job, key, shapes)
                bar.update(row["status"] == "done")
                for n in (s, t):
                    uses[n] -= 1
                    if uses[n] == 0:
                        shapes.pop(n, None)  # nothing needs it any more: the cluster frees its memory
                if s in source_uses and self._evaluated(job):
                    source_uses[s] -= 1
                    if source_uses[s] == 0:
                        distances.pop(s, None)
                if self.on_pair is not None:
                    self.on_pair(row)
                if self.checkpoint is not None and time.monotonic() - last_checkpoint > self.CHECKPOINT_SECONDS:
                    self.compute_seconds = time.perf_counter() - t0
                    self.checkpoint()
                    last_checkpoint = time.monotonic()
        finally:
            bar.close()
            self.compute_seconds = time.perf_counter() - t0

    def _evaluated(self, job: PairJob) -> bool:
        return self.evaluate and job.gt is not None

    def _count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows.values())

    def _finish(self, fut, stem: str, s: str, t: str, job: PairJob, key: str, shapes: Mapping[str, Any]
                ) -> dict[str, Any]:
        """The row of a finished pair future; its map and record are written when it succeeded."""
        row = self.rows[stem]
        try:
            outcome = fut.result()
        except Exception as exc:  # noqa: BLE001 - every failure is recorded, the batch goes on
            message = _one_line(exc)
            for n in (s, t):
                f = shapes.get(n)
                if f is not None and f.status == "error":
                    shape_msg = _one_line(f.exception())
                    self.shape_rows[n] = {"name": n, "path": str(self.coll.shapes[n].path), "status": "failed",
                                          "message": shape_msg}
                    message = f"shape {n} failed: {shape_msg}"
            row.update(status="failed", message=message)
            return row
        done = {**row, "status": "done", "map": f"{stem}.txt", "worker": outcome.worker,
                "n_source": outcome.n_source, "n_target": outcome.n_target, "metrics": outcome.metrics,
                "timings": outcome.timings, "warnings": list(outcome.warnings),
                "shared_basis": outcome.shared_basis, "message": ""}
        if outcome.cloud_normals:  # point clouds only: which estimated normals the map was made with
            done["cloud_normals"] = outcome.cloud_normals
        for name, report in outcome.shapes.items():
            known = self.shape_rows.setdefault(name, {"name": name, "path": str(self.coll.shapes[name].path),
                                                      "status": "done", **report})
            for stage, seconds in report["timings"].items():  # geodesics arrive with the evaluated pairs
                known["timings"].setdefault(stage, seconds)
        try:
            write_pair(self.out, stem, key, outcome, self.one_based, done)
        except OSError as exc:
            raise BatchError(f"cannot write the map of {stem} ({exc.strerror or exc})", path=self.out,
                             fix="Free some space or choose another --out; finished pairs are kept.") from None
        row.update(done)  # only now: an interrupted write leaves the pair 'remaining'
        return row


def _summary(run: _Run, coll, planned, pairs, template, settings, info, landmarks_dir, gt_dir, evaluate, use_cache,
             share_shapes, started, interrupted, version) -> dict[str, Any]:
    """The summary document (``summary.json``)."""
    rows = [run.rows[pair_name(s, t)] for s, t in planned]
    counts = Counter(r["status"] for r in rows)
    done = counts.get("done", 0)
    seconds = time.perf_counter() - started
    compute = run.compute_seconds
    mode = ("to-template" if template is not None else "all-pairs" if isinstance(pairs, str) and pairs == "all"
            else "pairs-file" if isinstance(pairs, (str, os.PathLike)) else "pairs")
    shapes = [run.shape_rows.get(n, {"name": n, "path": str(coll.shapes[n].path), "status": "not needed"})
              for n in coll.names]
    return {
        "format": SUMMARY_FORMAT, "version": SUMMARY_VERSION, "corrkit": version,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "collection": coll.origin, "out": str(run.out), "mode": mode, "template": template,
        "settings": {**settings, "min_component": settings.get("min_component"),
                     "landmarks_dir": None if landmarks_dir is None else str(landmarks_dir),
                     "gt_dir": None if gt_dir is None else str(gt_dir), "evaluate": evaluate,
                     "use_cache": use_cache, "share_shapes": share_shapes},
        "scheduler": dict(info),
        "counts": {"pairs": len(rows), "done": done, "skipped": counts.get("skipped", 0),
                   "failed": counts.get("failed", 0), "remaining": counts.get("remaining", 0),
                   "shapes": len(coll), "shapes_failed": sum(s.get("status") == "failed" for s in shapes)},
        "interrupted": interrupted,
        "seconds": seconds,
        "compute_seconds": compute,
        "pairs_per_minute": (60.0 * done / compute) if compute and done else None,
        "shapes": shapes,
        "pairs": rows,
        "failures": [{"source": r["source"], "target": r["target"], "message": r["message"]}
                     for r in rows if r["status"] == "failed"],
    }
