"""Suggested landmarks: the target vertices where one more landmark pair would help the map most.

A suggestion is a target vertex whose neighbourhood holds much unreliable area, away from the
landmarks already placed and from the earlier suggestions. With ``u = 1 - confidence``
(:func:`corrkit.confidence.map_confidence`) and vertex areas ``a``:

- the *unreliable mass* near j is ``s = H(a u) / H(a)``: the area-weighted uncertainty diffused
  by one implicit heat step of time ``(radius sqrt(area))^2`` (:func:`corrkit.smooth_steps.heat_smoother`),
  so a vertex inside a large wrong region scores higher than one at its edge or in a small one;
- the suggestions are picked greedily, each maximising ``(s(j) + floor) * cover(j)``, where
  ``cover(j) = 1 - exp(-d(j)^2 / (2 (radius sqrt(area))^2))`` and ``d(j)`` is the geodesic distance
  from j to the nearest landmark or earlier suggestion. ``floor`` (a small constant) makes a map
  that is reliable everywhere fall back to farthest-point order, which spreads landmarks over
  the shape.

The order is the greedy one: the most useful first. Indices are cleaned target vertices
(:func:`to_file_order` translates them for a file).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .shape import Shape

#: Length scale of the unreliable mass and of the spreading, in units of sqrt(area(target)).
RADIUS = 0.15
#: Added to the unreliable mass, so a fully reliable map falls back to farthest-point spreading.
FLOOR = 0.02


def unreliable_mass(target: Shape, confidence: np.ndarray, radius: float = RADIUS) -> np.ndarray:
    """``H(a (1 - confidence)) / H(a)`` ``(n,)``: the area-weighted uncertainty around each vertex."""
    from .confidence import _smoother

    u = 1.0 - np.clip(np.asarray(confidence, dtype=np.float64), 0.0, 1.0)
    t = (radius ** 2) * target.area
    smooth = _smoother(target, t / target.mean_edge_length ** 2)
    a = target.mass
    num, den = smooth(np.stack([a * u, a], axis=1)).T
    return np.clip(num / np.maximum(den, 1e-300), 0.0, 1.0)


def suggest_landmarks(target: Shape, confidence: np.ndarray, landmarks: np.ndarray | None = None, count: int = 5,
                      radius: float = RADIUS, floor: float = FLOOR) -> np.ndarray:
    """``count`` target vertices (cleaned, 0-based), most useful first, for the next landmark pairs.

    ``confidence (n,)``: per target vertex, in [0, 1] (1 = reliable); ``landmarks``: the ``(l, 2)``
    pairs already placed (their target vertices are avoided); ``radius``: the spreading length,
    in sqrt(area) units. See the module docstring. Returns fewer vertices only if the mesh has
    fewer than ``count``.
    """
    from .constraints import landmark_distances

    confidence = np.asarray(confidence, dtype=np.float64)
    n = target.n_vertices
    if confidence.shape != (n,):
        raise ValueError(f"confidence must have one value per target vertex ({n}), got {confidence.shape}")
    if not np.isfinite(confidence).all():
        raise ValueError("confidence holds NaN or infinite values")
    count = int(min(max(int(count), 0), n))
    score = unreliable_mass(target, confidence, radius) + float(floor)
    scale = 2.0 * (radius ** 2) * target.area
    nearest = np.full(n, np.inf)
    placed = [] if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1].tolist()
    if placed:
        nearest = landmark_distances(target, placed).min(axis=0)
    chosen: list[int] = []
    for _ in range(count):
        cover = -np.expm1(-np.where(np.isfinite(nearest), nearest, np.inf) ** 2 / scale)
        gain = score * cover
        gain[chosen + placed] = -1.0
        j = int(np.argmax(gain))
        chosen.append(j)
        nearest = np.minimum(nearest, landmark_distances(target, [j])[0])
    return np.asarray(chosen, dtype=np.int64)


def to_file_order(shape: Shape, vertices: np.ndarray) -> np.ndarray:
    """Cleaned vertex indices of ``shape`` as 0-based indices of its file."""
    return shape.to_file_indices(np.asarray(vertices, dtype=np.int64))
