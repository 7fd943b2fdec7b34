"""Geodesic errors of a map for the app's read-outs (error colours, the picked point, run results).

The definition is :func:`corrkit.evaluation.geodesic_errors`: one value per ground-truth row,
``d_M(gt_source[k], p2p[gt_target[k]]) / sqrt(area(M))``, with heat-method distances. Here it is
evaluated in chunks of source rows, so a worker can report progress and stop between chunks. The
heat solver of each shape is built once and kept while the shape lives.

The distance rows from the ground truth's source vertices do not depend on the map, only the look-up
does: they are kept in a :class:`GroundTruthDistances` table (one per source shape, for its latest
ground truth) when it fits :data:`TABLE_BYTES`, so every map after the first costs a look-up (err14:
FAUST_r, 3,462 source vertices: 6.4 s for the first map, milliseconds after). A cancelled fill keeps
its finished chunks; the next call goes on from there.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable

import numpy as np

#: The largest distance table kept per source shape (float64 ``sources x n``; FAUST_r: 138 MB).
TABLE_BYTES = 256 * 2**20
#: Distinct ground-truth source vertices whose heat distances are solved at once (between two
#: progress reports). A table is kept with the chunk it was filled by: the grouping of a multi-source
#: solve can change the last bits, and a table's values are the per-map path's for its chunk exactly.
CHUNK = 64

_solvers: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_tables: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_tables_lock = threading.Lock()


def solver_for(shape):
    """The :func:`corrkit.geodesics.geodesic_solver` of ``shape`` (built on first use, then reused)."""
    with _tables_lock:  # the re-match and the colours may ask at once: one factorisation
        solver = _solvers.get(shape)
        if solver is None:
            from corrkit.geodesics import geodesic_solver

            solver = _solvers[shape] = geodesic_solver(shape)
    return solver


class GroundTruthDistances:
    """Heat distances ``(sources, n)`` from the distinct ground-truth source vertices, filled once.

    Rows are computed ``chunk`` sources at a time, in the order and grouping :func:`map_errors`
    always used, so the values are those of the per-map computation bit for bit. Thread-safe: one
    caller fills, another waits (still calling its ``progress``, so it can be cancelled).
    """

    def __init__(self, source, gt_source: np.ndarray, chunk: int = CHUNK):
        self.source = weakref.ref(source)
        self.gt_source = np.asarray(gt_source, dtype=np.int64).ravel().copy()
        self.sources, self.row_of = np.unique(self.gt_source, return_inverse=True)
        self.chunk = int(chunk)
        self.scale = np.sqrt(float(source.area))
        self.table = np.empty((len(self.sources), source.n_vertices))
        self.filled = 0  # rows [0, filled) are computed
        self._lock = threading.Lock()

    def fill(self, progress: Callable[[float], None] | None = None) -> None:
        """Compute the missing rows (``progress(fraction)`` after each chunk; it may raise to cancel)."""
        while not self._lock.acquire(timeout=0.05):
            if progress is not None:
                progress(self.filled / max(len(self.sources), 1))
        try:
            solver = solver_for(self.source())
            while self.filled < len(self.sources):
                stop = min(self.filled + self.chunk, len(self.sources))
                self.table[self.filled:stop] = solver.distances(self.sources[self.filled:stop])
                self.filled = stop
                if progress is not None:
                    progress(stop / len(self.sources))
        finally:
            self._lock.release()

    def errors(self, gt_target: np.ndarray, p2p: np.ndarray, progress: Callable[[float], None] | None = None
               ) -> np.ndarray:
        """:func:`map_errors` of ``p2p`` at the rows ``(gt_source, gt_target)`` (filling the table first)."""
        self.fill(progress)
        matched = np.asarray(p2p, dtype=np.int64)[np.asarray(gt_target, dtype=np.int64).ravel()]
        d = self.table[self.row_of, np.maximum(matched, 0)]
        d = np.where(matched < 0, np.nan, d) if (matched < 0).any() else d
        return d / self.scale


def table_for(source, gt_source: np.ndarray, chunk: int = CHUNK) -> GroundTruthDistances | None:
    """The kept :class:`GroundTruthDistances` of ``source`` for these rows, filled ``chunk`` sources at a
    time (made, replacing another ground truth's or chunk's, on first use); None when it would exceed
    :data:`TABLE_BYTES`."""
    gs = np.asarray(gt_source, dtype=np.int64).ravel()
    with _tables_lock:
        table = _tables.get(source)
        if table is not None and table.chunk == int(chunk) and np.array_equal(table.gt_source, gs):
            return table
        if 8 * len(np.unique(gs)) * source.n_vertices > TABLE_BYTES:
            return None
        _tables.pop(source, None)  # (free the previous ground truth's table before allocating)
        table = _tables[source] = GroundTruthDistances(source, gs, chunk)
        return table


def map_errors(
    source,
    gt_source: np.ndarray,
    gt_target: np.ndarray,
    p2p: np.ndarray,
    chunk: int = CHUNK,
    progress: Callable[[float], None] | None = None,
    remember: bool = True,
) -> np.ndarray:
    """Geodesic error of ``p2p`` at every ground-truth row ``(rows,)``, in units of sqrt(area) of the source.

    ``progress(fraction)`` is called after each chunk of ``chunk`` distinct source vertices (it may
    raise to cancel). With ``remember`` the distance rows are kept for the next map of the same rows
    and chunk (:func:`table_for`); ``remember=False`` (a single picked point) leaves the kept table
    alone. Either way the values are :func:`map_errors_per_map`'s for this ``chunk``, bit for bit.
    """
    gs = np.asarray(gt_source, dtype=np.int64).ravel()
    gt = np.asarray(gt_target, dtype=np.int64).ravel()
    table = table_for(source, gs, chunk) if remember else None
    if table is not None:
        return table.errors(gt, p2p, progress)
    return map_errors_per_map(source, gs, gt, p2p, chunk, progress)


def map_errors_per_map(source, gt_source: np.ndarray, gt_target: np.ndarray, p2p: np.ndarray, chunk: int = CHUNK,
                       progress: Callable[[float], None] | None = None) -> np.ndarray:
    """:func:`map_errors` computed for this map alone (the path before err14; memory ``chunk * n``)."""
    from corrkit.evaluation import geodesic_errors

    gs = np.asarray(gt_source, dtype=np.int64).ravel()
    gt = np.asarray(gt_target, dtype=np.int64).ravel()
    solver = solver_for(source)
    out = np.empty(len(gs))
    uniq, inverse = np.unique(gs, return_inverse=True)
    for start in range(0, len(uniq), chunk):
        rows = np.flatnonzero((inverse >= start) & (inverse < start + chunk))
        out[rows] = geodesic_errors(p2p, gs[rows], gt[rows], distances=solver, area=float(source.area))
        if progress is not None:
            progress(min(1.0, (start + chunk) / max(len(uniq), 1)))
    return out
