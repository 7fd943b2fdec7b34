"""Landmark constraints shared by every refiner: a hard pin and landmark-anchored features.

Conventions (:mod:`corrkit.maps`): M = source (m vertices), N = target (n vertices), ``p2p[j]`` is
the source vertex of target vertex j; landmarks are an ``(l, 2)`` array of cleaned vertex indices
``[source, target]``, so a landmark pair holds when ``p2p[target] == source``.

Every pointwise step of a refiner with landmarks does two things:

- **Steering.** Each landmark gives one function on each shape that corresponds between them: the
  geodesic distance from its vertex (heat method, :class:`corrkit.geodesics.HeatGeodesics`), in
  units of sqrt(area), passed through ``r -> R (1 - exp(-r / R))`` (unit slope at the landmark,
  saturating at ``R`` = :data:`FEATURE_RADIUS`, so a landmark steers its own region most). These
  ``l`` columns, scaled by ``weight * sqrt(k_N)`` (the norm of the rows of the unit-area spectral
  embedding they are appended to), join the embedding of both shapes: a target vertex is then matched to a source
  vertex at the same distances from the landmarks near it.
- **Pinning.** After the step, ``p2p[target_landmark] = source_landmark`` for every landmark, so
  the next functional map is fitted to the landmarks too. Before pinning, each landmark's
  *residual* is recorded: the geodesic distance on the source, in units of sqrt(area(source)),
  between its source vertex and the match the step chose for its target vertex (how far the map
  disagrees with the landmark).

``weight = 0`` keeps the pin and the residuals without the features. Runs on farthest-point
samples add the landmark vertices to the samples (:func:`with_landmark_samples`), so the pins hold
on the working map as well as on the dense one.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .maps import nearest_neighbors

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .maps import InitialMap
    from .shape import Shape

#: Saturation radius ``R`` of the landmark features, in units of sqrt(area).
FEATURE_RADIUS = 0.3
#: The features' scale is ``weight sqrt(k0) (k0 / k_N)^WEIGHT_DECAY`` at basis size ``k_N``
#: (``k0``: the refiner's first size), so their pull relative to the spectral rows eases as k grows.
WEIGHT_DECAY = -0.5

#: Geodesic rows kept per shape by :func:`landmark_distances`.
ROW_CACHE_BYTES = 64 * 2**20
_geodesic_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def as_landmarks(landmarks: ArrayLike | None) -> np.ndarray | None:
    """``landmarks`` as an ``(l, 2)`` int64 array, or None when there are none."""
    if landmarks is None:
        return None
    arr = np.asarray(landmarks, dtype=np.int64).reshape(-1, 2)
    return arr if len(arr) else None


def landmark_distances(shape: Shape, vertices: np.ndarray) -> np.ndarray:
    """Heat-method geodesic distances ``(len(vertices), n)`` from each vertex to every vertex of ``shape``.

    The solver (two sparse factorisations) and the most recent rows (up to :data:`ROW_CACHE_BYTES`
    per shape) are cached per :class:`~corrkit.shape.Shape` object for its lifetime, so
    re-matching after a landmark edit only solves for new landmarks.
    """
    from collections import OrderedDict

    from .geodesics import geodesic_solver

    entry = _geodesic_cache.get(shape)
    if entry is None:
        entry = _geodesic_cache[shape] = {"solver": geodesic_solver(shape, for_matching=True), "rows": OrderedDict()}
    rows: OrderedDict[int, np.ndarray] = entry["rows"]
    vertices = np.asarray(vertices, dtype=np.int64).ravel()
    if not len(vertices):
        return np.zeros((0, shape.n_vertices))
    missing = [int(v) for v in dict.fromkeys(vertices.tolist()) if int(v) not in rows]
    found = {}
    if missing:
        found = dict(zip(missing, entry["solver"].distances(missing), strict=True))
    out = np.stack([found[int(v)] if int(v) in found else rows[int(v)] for v in vertices])
    for v in vertices.tolist():
        if v in found:
            rows[v] = found[v]
        rows.move_to_end(v)
    keep = max(len(set(vertices.tolist())), ROW_CACHE_BYTES // max(8 * shape.n_vertices, 1))
    while len(rows) > keep:
        rows.popitem(last=False)
    return out


def landmark_features(distances: np.ndarray, area: float, radius: float = FEATURE_RADIUS) -> np.ndarray:
    """Features ``(n, l)`` from distances ``(l, n)``: ``R (1 - exp(-d / (R sqrt(area))))``, ``R = radius``.

    Dimensionless (invariant to scaling the mesh); slope 1 per sqrt(area) at the landmark.
    """
    r = np.asarray(distances, dtype=np.float64).T / np.sqrt(area)
    if not np.isfinite(radius):
        return np.where(np.isfinite(r), r, 0.0)
    out = radius * -np.expm1(-r / radius)
    out[~np.isfinite(out)] = radius  # another connected component: as far as it gets
    return out


def with_landmark_samples(idx: np.ndarray, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``idx`` with the landmark ``vertices`` appended where missing, and each landmark's position.

    Returns ``(samples, positions)`` with ``samples[positions[i]] == vertices[i]``; the first
    ``len(idx)`` samples are unchanged.
    """
    idx = np.asarray(idx, dtype=np.int64)
    vertices = np.asarray(vertices, dtype=np.int64)
    extra = np.array([v for v in dict.fromkeys(vertices.tolist()) if v not in set(idx.tolist())], dtype=np.int64)
    samples = np.concatenate([idx, extra]) if len(extra) else idx
    where = {int(v): i for i, v in enumerate(samples.tolist())}
    return samples, np.array([where[int(v)] for v in vertices], dtype=np.int64)


@dataclass
class LandmarkTerms:
    """The landmark pins and features on one pair of working vertex sets (all vertices or samples).

    ``pos_M``/``pos_N`` (l,): the landmarks' positions in the working sets; ``feat_M (m', l)``,
    ``feat_N (n', l)``: their features on the working vertices; ``dist_M (l, m)``: geodesic
    distances on the whole source (for the residuals); ``idx_M``: working -> source vertex (None:
    all vertices).
    """

    pos_M: np.ndarray
    pos_N: np.ndarray
    feat_M: np.ndarray
    feat_N: np.ndarray
    dist_M: np.ndarray
    idx_M: np.ndarray | None
    weight: float
    area_M: float
    area_N: float
    k_start: int | None = None  # the refiner's first basis size (the features' scale is set there)

    @property
    def count(self) -> int:
        """Number of landmarks."""
        return len(self.pos_N)

    def columns(self, k_N: int) -> tuple[np.ndarray, np.ndarray] | None:
        """``(target columns (n', l), source columns (m', l))`` to append to the embedding, or None (weight 0)."""
        if self.weight <= 0:
            return None
        k0 = self.k_start or k_N
        s = self.weight * np.sqrt(k0) * (k0 / k_N) ** WEIGHT_DECAY
        return s * self.feat_N, s * self.feat_M

    def residuals(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Each landmark's residual ``(l,)`` in sqrt(area(M)) units, from the step's spectral embedding.

        ``X (n', d)``/``Y (m', d)``: the target/source rows of the working sets *without* any
        landmark columns. A landmark's residual is the geodesic distance on the source between its
        source vertex and the source row nearest to its target row: where the functional map alone
        sends the landmark (its own pin and features would otherwise pull it home).
        """
        chosen = nearest_neighbors(X[self.pos_N], Y)
        if self.idx_M is not None:
            chosen = self.idx_M[chosen]
        return self.dist_M[np.arange(self.count), chosen] / np.sqrt(self.area_M)

    def pin(self, p2p: np.ndarray) -> np.ndarray:
        """A pinned copy of the working map: ``p2p[pos_N] = pos_M``."""
        out = np.array(p2p, copy=True)
        out[self.pos_N] = self.pos_M
        return out

    def match(self, X: np.ndarray, Y: np.ndarray, k_N: int, solve: Callable[[np.ndarray, np.ndarray], np.ndarray],
              spectral: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(pinned map, residuals)`` of one pointwise step: ``solve(X', Y')`` on the embedding with the features.

        ``X``, ``Y``: the step's rows without landmark columns, whose first ``spectral`` columns
        (None: all) are the spectral embedding (other extra columns may follow); ``k_N``: the
        target basis size (the features' scale).
        """
        d = X.shape[1] if spectral is None else int(spectral)
        res = self.residuals(X[:, :d], Y[:, :d])
        cols = self.columns(k_N)
        if cols is not None:
            X, Y = np.hstack([X, cols[0]]), np.hstack([Y, cols[1]])
        return self.pin(solve(X, Y)), res


class LandmarkConstraints:
    """A pair's landmarks with their distances and features on all vertices; :meth:`terms` restricts them.

    ``landmarks``: ``(l, 2)`` cleaned ``[source, target]`` indices; ``weight``: the steering weight
    (the refiners' ``landmark_weight``).
    """

    def __init__(self, source, target, landmarks, weight: float, radius: float = FEATURE_RADIUS,
                 k_start: int | None = None):
        lm = as_landmarks(landmarks)
        if lm is None:
            raise ValueError("LandmarkConstraints needs at least one landmark")
        for side, shape, label in ((0, source, "source"), (1, target, "target")):
            if lm[:, side].min() < 0 or lm[:, side].max() >= shape.n_vertices:
                raise ValueError(f"a landmark's {label} vertex is outside the {label} mesh")
        self.source, self.target = source, target
        self.landmarks = lm
        self.weight = float(weight)
        self.area_M, self.area_N = float(source.area), float(target.area)
        self.dist_M = landmark_distances(source, lm[:, 0])
        self._dist_N = None
        self.radius = float(radius)
        self.k_start = k_start
        self._feat: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_init(cls, source: Shape, target: Shape, init: InitialMap, weight: float) -> LandmarkConstraints | None:
        """The constraints of the landmarks an initial map carries (``init.info["landmarks"]``), or None."""
        lm = as_landmarks(getattr(init, "info", {}).get("landmarks"))
        return None if lm is None else cls(source, target, lm, weight, k_start=int(min(np.shape(init.C))))

    def features(self) -> tuple[np.ndarray, np.ndarray]:
        """``(feat_M (m, l), feat_N (n, l))`` on all vertices (computed once; none needed at weight 0)."""
        if self._feat is None:
            if self.weight > 0:
                dist_N = landmark_distances(self.target, self.landmarks[:, 1])
                self._feat = (landmark_features(self.dist_M, self.area_M, self.radius),
                              landmark_features(dist_N, self.area_N, self.radius))
            else:
                l = len(self.landmarks)
                self._feat = (np.zeros((self.source.n_vertices, l)), np.zeros((self.target.n_vertices, l)))
        return self._feat

    def terms(self, idx_M: np.ndarray | None = None, idx_N: np.ndarray | None = None) -> LandmarkTerms:
        """The terms on working sets ``idx_M``/``idx_N`` (None: all vertices); each must hold the landmarks."""
        fM, fN = self.features()

        def restrict(idx, vertices, feat):
            if idx is None:
                return vertices, feat
            pos = {int(v): i for i, v in enumerate(np.asarray(idx).tolist())}
            missing = [int(v) for v in vertices if int(v) not in pos]
            if missing:
                raise ValueError(f"landmark vertex {missing[0]} is not among the working samples")
            return np.array([pos[int(v)] for v in vertices], dtype=np.int64), feat[idx]

        pos_M, feat_M = restrict(idx_M, self.landmarks[:, 0], fM)
        pos_N, feat_N = restrict(idx_N, self.landmarks[:, 1], fN)
        return LandmarkTerms(pos_M, pos_N, feat_M, feat_N, self.dist_M,
                             None if idx_M is None else np.asarray(idx_M), self.weight, self.area_M, self.area_N,
                             self.k_start)

    def pin_dense(self, p2p: np.ndarray) -> np.ndarray:
        """A dense map with every landmark pinned (a copy)."""
        out = np.array(p2p, copy=True)
        out[self.landmarks[:, 1]] = self.landmarks[:, 0]
        return out
