"""Geodesic errors of a map for the app's read-outs (error colours, the picked point, run results).

The definition is :func:`corrkit.evaluation.geodesic_errors`: one value per ground-truth row,
``d_M(gt_source[k], p2p[gt_target[k]]) / sqrt(area(M))``, with heat-method distances. Here it is
evaluated in chunks of source rows, so memory stays at ``chunk * n`` floats and a worker can report
progress and stop between chunks. The heat solver of each shape is built once and kept while the
shape lives.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np

_solvers: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def solver_for(shape):
    """The :func:`corrkit.evaluation.geodesic_solver` of ``shape`` (built on first use, then reused)."""
    solver = _solvers.get(shape)
    if solver is None:
        from corrkit.evaluation import geodesic_solver

        solver = _solvers[shape] = geodesic_solver(shape)
    return solver


def map_errors(
    source,
    gt_source: np.ndarray,
    gt_target: np.ndarray,
    p2p: np.ndarray,
    chunk: int = 64,
    progress: Callable[[float], None] | None = None,
) -> np.ndarray:
    """Geodesic error of ``p2p`` at every ground-truth row ``(rows,)``, in units of sqrt(area) of the source.

    ``progress(fraction)`` is called after each chunk of ``chunk`` distinct source vertices (it may
    raise to cancel).
    """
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
