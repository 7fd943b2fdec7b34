"""Triangles and edges of any shape, a point cloud's from its points' local triangulations.

The face-based signals of :mod:`corrkit.confidence_signals` (fold-over, edge stretch) and the
winding test :func:`orientation_sign` need triangles. A mesh has its faces. A point cloud gets the
*one-ring triangles* of the local Delaunay triangulations that its robust Laplacian is built from
(Sharp & Crane 2020, section 5.7; :func:`corrkit.pointcloud.surface_point_cloud_laplacian`): each
point's :data:`corrkit.pointcloud.POINT_CLOUD_NEIGHBORS` nearest points that lie along the surface
(:func:`corrkit.pointcloud.surface_neighbours`) and whose normals agree with its own (dot >= 0, so no
triangle bridges two parts that touch), triangulated in its tangent plane
(:func:`corrkit.local_delaunay.local_delaunay_faces`); the triangles of the point's fan, each wound
so that its normal agrees with the point's normal (outward for the cloud's outward normals,
:attr:`corrkit.shape.Shape.normals`). Every triangle of the union appears up to three times (once
per corner's fan); counting a triangle once per fan that holds it is what the per-vertex signals
want (a vertex's own fan is its one ring).

:func:`shape_normals` gives the vertex normals the fold-over compares with: a mesh's area-weighted
face normals, a cloud's :attr:`~corrkit.shape.Shape.normals`. A cloud's triangles are cached per shape
object (0.6 s at 5,000 points).
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .shape import Shape

_TRIANGLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def cloud_triangles(P: np.ndarray, normals: np.ndarray, k: int | None = None,
                    max_tilt: float | None = None) -> np.ndarray:
    """The one-ring triangles ``(t, 3)`` of every point's local Delaunay triangulation (module docstring).

    ``P (n, 3)`` points, ``normals (n, 3)`` oriented normals (any length), ``k`` neighbours (default
    :data:`corrkit.pointcloud.POINT_CLOUD_NEIGHBORS`), ``max_tilt`` degrees (default
    :data:`corrkit.pointcloud.MAX_TILT`). Row ``[i, a, b]``: centre ``i`` first, wound so that
    ``(p_a - p_i) x (p_b - p_i)`` has a non-negative dot product with ``normals[i]``.
    """
    from .local_delaunay import local_delaunay_faces
    from .pointcloud import POINT_CLOUD_NEIGHBORS, surface_neighbours, tangent_coordinates, unit_normals

    P = np.ascontiguousarray(P, dtype=np.float64)
    if len(P) < 3:
        return np.zeros((0, 3), dtype=np.int64)
    N = unit_normals(normals)
    k = POINT_CLOUD_NEIGHBORS if k is None else int(k)
    _, idx, keep = surface_neighbours(P, N, min(k, len(P) - 1), max_tilt)
    keep &= np.einsum("nd,nkd->nk", N, N[idx]) >= 0.0
    rows, a, b = local_delaunay_faces(tangent_coordinates(P, N, idx), keep)
    T = np.stack([rows, idx[rows, a], idx[rows, b]], axis=1).astype(np.int64)
    normal = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    flip = np.einsum("ij,ij->i", normal, N[T[:, 0]]) < 0
    T[flip] = T[flip][:, [0, 2, 1]]
    return T


def shape_triangles(shape: Shape) -> np.ndarray:
    """``(t, 3)``: a mesh's faces, or a point cloud's :func:`cloud_triangles` (cached per shape)."""
    if not shape.is_point_cloud:
        return shape.faces
    if shape not in _TRIANGLES:
        _TRIANGLES[shape] = cloud_triangles(shape.vertices, shape.normals)
    return _TRIANGLES[shape]


def shape_edges(shape: Shape) -> np.ndarray:
    """Unique undirected edges ``(e, 2)`` of :func:`shape_triangles` (a mesh's edges; a cloud's one rings')."""
    from .geometry import edges

    return edges(shape_triangles(shape))


def shape_normals(shape: Shape) -> np.ndarray:
    """Vertex normals ``(n, 3)`` of the fold-over: a mesh's area-weighted face normals, a cloud's own normals."""
    if shape.is_point_cloud:
        return np.asarray(shape.normals)
    from .geometry import vertex_normals

    return vertex_normals(shape.vertices, shape.faces)
