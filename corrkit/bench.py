"""``corrkit bench``: several refiners on the same initial maps over a dataset's pairs.

For every pair (source = first name, target = second) and every *setting* (``landmarks``: the 5
ground-truth landmarks of the dataset; ``auto``: none), ONE initial map is computed and handed,
as an identical copy, to every method; each refiner's step iterator is consumed to its end. Every
map is scored by :mod:`corrkit.evaluation` (heat-method geodesics on the source, errors in units
of sqrt(area(source))), and the stages are timed:

- per pair: ``load``, ``laplacian``, ``eigenbasis`` (both shapes, fresh: the eigenbasis disk cache
  is bypassed unless ``eig_cache=True``);
- per setting: ``initial_map`` (which includes the descriptors) and ``descriptors`` (if the
  initialiser reports it in ``init.info["timings"]["descriptors"]``);
- per method: ``refinement`` (only the iterator's own work, plus the dense map of the last state;
  scoring the intermediate states for the error-vs-iteration curve is not timed).

Entry points: :func:`run_bench` (library), :func:`main` (``argv`` list, for the CLI), and
:func:`add_arguments` + :func:`run_from_args` to mount the options on an existing sub-parser.
"""

from __future__ import annotations

import copy
import json
import os
import platform
import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from . import evaluation as ev
from .bench_report import ERROR_SCALE, format_table, summarize, write_plots

if TYPE_CHECKING:
    from .datasets import CorrespondenceDataset
    from .geodesics import HeatGeodesics
    from .maps import InitialMap
    from .shape import Shape

SETTINGS = ("landmarks", "auto")
DEFAULT_METHODS = ("init", "icp", "zoomout")


# ---------------------------------------------------------------------------------------------
# Methods
# ---------------------------------------------------------------------------------------------


@dataclass
class Method:
    """One benchmarked method.

    ``refiner`` is a registry refiner name, a callable ``fn(source, target, init, **params) ->
    Iterator[RefineState]``, or None for the initial map itself (label ``init``).
    """

    label: str
    refiner: str | Callable[..., Iterator[Any]] | None
    params: dict[str, Any] = field(default_factory=dict)

    def iterate(self, source: Shape, target: Shape, init: InitialMap) -> Iterator[Any]:
        """The refiner's step iterator on (a copy of) ``init``."""
        if callable(self.refiner):
            return self.refiner(source, target, init, **self.params)
        from .pipeline import refine

        return refine(source, target, init, self.refiner, self.params)

    def resolved_params(self) -> dict[str, Any]:
        """Declared defaults overridden by ``params`` (registry refiners), else ``params``."""
        if isinstance(self.refiner, str):
            from .registry import registry

            return registry().get("refiner", self.refiner).resolve(self.params)
        return dict(self.params)


def parse_method(text: str) -> Method:
    """Parse ``name`` or ``name:key=value:key=value`` (e.g. ``zoomout:samples=500``); label = text.

    ``init`` (or ``initial``) is the initial map itself, without refinement.
    """
    text = text.strip()
    name, *rest = text.split(":")
    params: dict[str, Any] = {}
    for item in rest:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            from .errors import ParameterError

            raise ParameterError(f"method '{text}': expected key=value after ':', got {item!r}",
                                 fix="Write methods as name or name:key=value:key=value.")
        params[key.strip()] = value.strip()
    if name in ("init", "initial"):
        return Method(text, None, {})
    return Method(text, name, params)


def parse_methods(methods: str | Iterable[str | Method]) -> list[Method]:
    """Methods from a comma-separated string or a list of strings / :class:`Method`."""
    if isinstance(methods, str):
        methods = [m for m in methods.split(",") if m.strip()]
    out = [m if isinstance(m, Method) else parse_method(m) for m in methods]
    labels = [m.label for m in out]
    if len(set(labels)) != len(labels):
        raise ValueError(f"duplicate method labels in {labels}")
    return out


def _eigenpairs_needed(init_spec, init_values: Mapping[str, Any], methods: Sequence[Method]) -> int:
    """Eigenpairs any stage will ask for, from the plugins' declarations (one timed eigensolve serves all).

    A callable refiner declares nothing: it computes what it needs itself, inside its timed stage.
    """
    from .pipeline import eigenpairs_needed
    from .registry import registry

    count = eigenpairs_needed(init_spec, init_values)
    for m in methods:
        if isinstance(m.refiner, str):
            count = max(count, eigenpairs_needed(init_spec, init_values, registry().get("refiner", m.refiner),
                                                 m.resolved_params()))
    return count


# ---------------------------------------------------------------------------------------------
# Scoring
# ---------------------------------------------------------------------------------------------


class GeodesicCache:
    """All-pairs source geodesics, kept in memory for the last few shapes (and on disk)."""

    def __init__(self, size: int = 2):
        self.size = size
        self._items: OrderedDict[str, np.ndarray] = OrderedDict()
        self.seconds = 0.0

    def get(self, shape: Shape) -> np.ndarray:
        """The (n, n) float32 distance matrix of ``shape``."""
        key = shape.content_key
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        t = time.perf_counter()
        D = ev.all_pairs_geodesics(shape)
        self.seconds += time.perf_counter() - t
        self._items[key] = D
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        return D


def score_map(p2p: np.ndarray, source: Shape, target: Shape, gt_source: np.ndarray, gt_target: np.ndarray,
              D: np.ndarray | HeatGeodesics, gt_target_sym: np.ndarray | None = None) -> dict[str, Any]:
    """Metrics of one map (``p2p``: target -> source): errors, AUC, smoothness, coverage, flips.

    Returns a dict with ``mean``, ``median``, ``auc``, ``smoothness``, ``coverage`` (vertex
    fraction), ``coverage_area``, ``bijectivity`` and, with the mirrored ground truth, ``sym_mean``
    (the error against the left-right flipped ground truth) and ``flipped`` (``sym_mean < mean``).
    The raw per-line errors are returned under ``errors`` (float32).
    """
    err = ev.geodesic_errors(p2p, gt_source, gt_target, distances=D, area=source.area)
    out: dict[str, Any] = {
        "mean": float(err.mean()),
        "median": float(np.median(err)),
        "auc": ev.cqc_auc(err),
        "smoothness": ev.map_smoothness(p2p, source, target),
        "coverage": ev.coverage(p2p, source.n_vertices),
        "coverage_area": ev.coverage(p2p, source.n_vertices, source.mass),
        "bijectivity": ev.bijectivity(p2p, source.n_vertices),
        "errors": err.astype(np.float32),
    }
    if gt_target_sym is not None:
        sym = float(ev.mean_geodesic_error(p2p, gt_source, gt_target_sym, distances=D, area=source.area))
        out["sym_mean"] = sym
        out["flipped"] = bool(sym < out["mean"])
    return out


def _mean_error_quick(p2p, gt_source, gt_target, D, area) -> float:
    return float(np.mean(D[gt_source, p2p[gt_target]]) / np.sqrt(area))


# ---------------------------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------------------------


def _copy_init(init):
    out = copy.copy(init)
    out.C = np.array(init.C, copy=True)
    out.p2p = None if init.p2p is None else np.array(init.p2p, copy=True)
    out.info = dict(init.info)
    return out


def run_method(method: Method, source: Shape, target: Shape, init: InitialMap,
               curve_fn: Callable[[np.ndarray], float] | None = None) -> tuple[np.ndarray, float, list[dict[str, Any]]]:
    """Consume one method's iterator; returns ``(final p2p, refinement seconds, curve)``.

    The seconds count the iterator's own work and the dense map of the last state. ``curve`` has
    one ``{"step", "k", "mean", "energy"}`` per yielded state that carries its dense map when
    ``curve_fn`` (p2p -> error) is given: the steps of sampled methods, whose dense map would have
    to be computed just for the curve, are left out (their final state is always scored).
    """
    if method.refiner is None:
        if init.p2p is not None:
            return np.asarray(init.p2p), 0.0, []
        from .maps import fmap_to_p2p

        t = time.perf_counter()
        kN, kM = init.C.shape
        p2p = fmap_to_p2p(init.C, source.eigenbasis(kM)[1], target.eigenbasis(kN)[1], "adjoint")
        return p2p, time.perf_counter() - t, []
    seconds = 0.0
    curve: list[dict[str, Any]] = []
    last = None
    t = time.perf_counter()
    iterator = method.iterate(source, target, _copy_init(init))
    seconds += time.perf_counter() - t
    while True:
        t = time.perf_counter()
        try:
            state = next(iterator)
        except StopIteration:
            seconds += time.perf_counter() - t
            break
        seconds += time.perf_counter() - t
        last = state
        if curve_fn is not None and state.has_dense:
            curve.append({"step": int(state.step), "k": int(state.k), "mean": curve_fn(state.p2p),
                          "energy": float(state.energy)})
    if last is None:
        raise RuntimeError(f"refiner {method.label} yielded no state")
    t = time.perf_counter()
    p2p = last.p2p
    seconds += time.perf_counter() - t
    if curve_fn is not None and (not curve or curve[-1]["step"] != int(last.step)):
        curve.append({"step": int(last.step), "k": int(last.k), "mean": curve_fn(p2p), "energy": float(last.energy)})
    return np.asarray(p2p), seconds, curve


def bench_pair(
    dataset: CorrespondenceDataset,
    pair: tuple[str, str],
    methods: Sequence[Method],
    settings: Sequence[str] = SETTINGS,
    init_name: str = "fmap",
    init_params: Mapping[str, Mapping[str, Any]] | None = None,
    landmark_rows: Sequence[int] | None = None,
    geodesics: GeodesicCache | None = None,
    curves: bool = True,
    eig_cache: bool = False,
    eig_k: int | None = None,
    threads: int | None = None,
) -> dict[str, Any]:
    """Benchmark one pair: shared stages, one initial map per setting, every method on it.

    ``init_params`` maps a setting to initialiser parameters. Returns a record for
    :func:`summarize`; each method's per-line errors are kept as a float32 array under ``errors``
    (for the pooled CQC curve) and dropped when written as JSON. ``threads`` caps every stage's
    thread pools, as in :func:`corrkit.pipeline.run_match`.
    """
    from .threads import thread_budget

    with thread_budget(threads):
        return _bench_pair(dataset, pair, methods, settings, init_name, init_params, landmark_rows, geodesics,
                           curves, eig_cache, eig_k)


def _bench_pair(dataset, pair, methods, settings, init_name, init_params, landmark_rows, geodesics, curves,
                eig_cache, eig_k) -> dict[str, Any]:
    """:func:`bench_pair` inside its thread budget."""
    from .datasets import LANDMARK_ROWS
    from .pipeline import initial_map
    from .registry import registry
    from .threads import blas_threads

    src_name, tgt_name = pair
    stages: dict[str, float] = {}
    t = time.perf_counter()
    source, target = dataset.load(src_name), dataset.load(tgt_name)
    stages["load"] = time.perf_counter() - t
    t = time.perf_counter()
    for s in (source, target):
        s.laplacian  # noqa: B018 - cached property, computed here to time it
    stages["laplacian"] = time.perf_counter() - t

    ispec = registry().get("initialiser", init_name)
    ivals = {st: ispec.resolve((init_params or {}).get(st)) for st in settings}
    k = eig_k or max(_eigenpairs_needed(ispec, v, methods) for v in ivals.values())
    t = time.perf_counter()
    if k:
        with blas_threads(None):  # the whole budget, as corrkit match does for the eigensolver
            for s in (source, target):
                s.eigenbasis(k, use_cache=eig_cache)
    stages["eigenbasis"] = time.perf_counter() - t

    gs, gt = dataset.ground_truth(src_name, tgt_name, shapes=(source, target))
    try:
        gt_sym = dataset.vts(tgt_name, symmetric=True, shape=target)
    except Exception:
        gt_sym = None
    lm = None
    if "landmarks" in settings:
        lm = dataset.landmarks(src_name, tgt_name, landmark_rows or LANDMARK_ROWS, shapes=(source, target))
    geodesics = geodesics or GeodesicCache()
    D = geodesics.get(source)
    area = source.area
    curve_fn = (lambda p: _mean_error_quick(p, gs, gt, D, area)) if curves else None

    record: dict[str, Any] = {"source": src_name, "target": tgt_name, "n_source": source.n_vertices,
                              "n_target": target.n_vertices, "stages": stages, "settings": {}}
    with blas_threads(1):  # as corrkit match: small products on one thread, large ones within the budget
        for setting in settings:
            landmarks = lm if setting == "landmarks" else None
            t = time.perf_counter()
            init = initial_map(source, target, landmarks, init_name, ivals[setting])
            init_seconds = time.perf_counter() - t
            timings = init.info.get("timings") if isinstance(init.info.get("timings"), dict) else {}
            rec = {"initial_map": init_seconds, "descriptors": timings.get("descriptors"),
                   "k0": int(min(init.C.shape)), "methods": {}}
            if "search" in init.info:  # the initialiser's hypothesis search: candidates, scores, choice
                rec["search"] = init.info["search"]
            for m in methods:
                p2p, secs, curve = run_method(m, source, target, init, curve_fn)
                scores = score_map(p2p, source, target, gs, gt, D, gt_sym)
                scores["refinement"] = secs
                scores["total"] = stages["load"] + stages["laplacian"] + stages["eigenbasis"] + init_seconds + secs
                if curve:
                    scores["curve"] = curve
                rec["methods"][m.label] = scores
            record["settings"][setting] = rec
    return record


def environment() -> dict[str, Any]:
    """Versions and machine facts recorded with every benchmark."""
    import scipy

    from .threads import available_cores

    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "machine": platform.machine(), "cores": available_cores(), "platform": platform.platform()}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if k != "errors"}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, float)):
        return None if not np.isfinite(obj) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _pair_job(dataset_dir: str, pair, args, curves, eig_cache, eig_k, threads) -> dict[str, Any]:
    """One pair in a worker process (:func:`run_bench` with ``jobs > 1``)."""
    from .allocator import tune_allocator
    from .datasets import CorrespondenceDataset

    tune_allocator()  # as in the parent (the CLI), so parallel runs time the same allocator

    dataset = CorrespondenceDataset(dataset_dir, cache_shapes=False)
    return bench_pair(dataset, pair, *args, GeodesicCache(), curves, eig_cache, eig_k, threads)


def _parallel_pairs(dataset_dir, pairs, args, curves, eig_cache, eig_k, threads, jobs) -> Iterator[dict[str, Any]]:
    """Records of ``pairs`` in order, computed by ``jobs`` worker processes."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not fork: a forked child inherits the parent's BLAS thread pools mid-state.
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_pair_job, dataset_dir, pair, args, curves, eig_cache, eig_k, threads)
                   for pair in pairs]
        for future in futures:
            yield future.result()


def run_bench(
    dataset_dir: str | os.PathLike,
    pairs: Sequence[tuple[str, str]] | None = None,
    methods: str | Sequence[str | Method] = DEFAULT_METHODS,
    settings: Sequence[str] = SETTINGS,
    json_out: str | os.PathLike | None = None,
    init_name: str = "fmap",
    init_params: Mapping[str, Any] | None = None,
    auto_init_params: Mapping[str, Any] | None = None,
    landmark_rows: Sequence[int] | None = None,
    curves: bool = True,
    plot_dir: str | os.PathLike | None = None,
    eig_cache: bool = False,
    eig_k: int | None = None,
    threads: int | None = None,
    limit: int | None = None,
    quiet: bool = False,
    print_table: bool = True,
    stream: TextIO | None = None,
    jobs: int = 1,
) -> dict[str, Any]:
    """Run the benchmark and return its JSON-ready result (also printed as a table).

    ``dataset_dir``: a dataset folder (or name under ``CORRKIT_DATASETS``). ``pairs``: list of
    ``(source, target)`` names (default: the 45 pairs among shapes 80-89). ``methods``: labels like
    ``init``, ``icp``, ``zoomout``, ``zoomout:samples=500`` (see :func:`parse_method`), or
    :class:`Method` objects. ``settings``: ``landmarks`` and/or ``auto``. ``init_params`` apply to
    both settings, ``auto_init_params`` override them in the ``auto`` setting. ``threads`` limits
    BLAS threads in every timed stage (None: the eigensolver uses all cores and the other stages
    keep their own settings, as in ``corrkit match``). ``limit`` keeps the first pairs only.
    Writes ``json_out`` and, with ``plot_dir``, CQC and error-vs-iteration PNGs. Progress lines go
    to ``stream`` (default stderr) unless ``quiet``; the table goes to stdout unless
    ``print_table=False``. ``jobs > 1`` benchmarks that many pairs at once in worker processes,
    each with a budget of one thread unless ``threads`` says otherwise (timings then include the
    workers' competition for memory bandwidth; errors are unchanged).
    """
    from .datasets import CorrespondenceDataset

    for s in settings:
        if s not in SETTINGS:
            raise ValueError(f"unknown setting {s!r} (use {', '.join(SETTINGS)})")
    stream = stream or sys.stderr
    dataset = CorrespondenceDataset(dataset_dir, cache_shapes=False)
    pairs = list(pairs) if pairs is not None else dataset.bench_pairs()
    if limit:
        pairs = pairs[:limit]
    mlist = parse_methods(methods)
    labels = [m.label for m in mlist]
    per_setting = {"landmarks": dict(init_params or {}), "auto": {**(init_params or {}), **(auto_init_params or {})}}
    geodesics = GeodesicCache()
    records = []
    t_start = time.perf_counter()
    args = (mlist, settings, init_name, per_setting, landmark_rows)
    if jobs > 1:
        results = _parallel_pairs(str(dataset.directory), pairs, args, curves, eig_cache, eig_k,
                                  threads if threads is not None else 1, jobs)
    else:
        results = (bench_pair(dataset, pair, *args, geodesics, curves, eig_cache, eig_k, threads) for pair in pairs)
    for i, pair in enumerate(pairs, 1):
        t = time.perf_counter()
        rec = next(results)
        records.append(rec)
        if not quiet:
            parts = []
            for setting in settings:
                ms = rec["settings"][setting]["methods"]
                parts.append(setting + " " + " ".join(f"{lab}={ms[lab]['mean'] * ERROR_SCALE:.1f}" for lab in labels))
            print(f"[{i}/{len(pairs)}] {pair[0]} -> {pair[1]}: " + "; ".join(parts)
                  + f" ({time.perf_counter() - t:.1f} s)", file=stream, flush=True)
    summary = summarize(records, settings, labels)
    table = format_table(summary, settings, labels)
    result = {
        "dataset": str(dataset.directory),
        "pairs": [list(p) for p in pairs],
        "settings": list(settings),
        "methods": [{"label": m.label, "refiner": m.refiner if isinstance(m.refiner, str) or m.refiner is None
                     else getattr(m.refiner, "__name__", repr(m.refiner)), "params": m.params} for m in mlist],
        "initialiser": {"name": init_name, "params": per_setting},
        "landmark_rows": list(landmark_rows) if landmark_rows else None,
        "threads": threads,
        "eig_cache": eig_cache,
        "environment": environment(),
        "wall_seconds": time.perf_counter() - t_start,
        "geodesic_seconds": geodesics.seconds,
        "summary": summary,
        "per_pair": records,
        "table": table,
    }
    if print_table:
        print(table, flush=True)
    if json_out is not None:
        from .atomicio import write_text

        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        write_text(json_out, json.dumps(_jsonable(result), indent=1))
    if plot_dir is not None:
        result["plots"] = [str(p) for p in write_plots(summary, settings, labels, plot_dir)]
    return result


# The command line lives in bench_cli; these names are part of this module's API.
from .bench_cli import _kv, add_arguments, main, run_from_args  # noqa: E402, F401

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
