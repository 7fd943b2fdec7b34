"""Study (issue 14, round 10): repairing a point cloud's shortcuts from its partner shape.

Not in the product: it lost on FAUST_r training pairs (docs/studies/pcpair10.md).

Where two parts of a sampled body touch (an arm against the torso), the gap between them is below
the sampling, and no local rule tells the neighbours across the contact from those along the
surface: the cloud's Laplacian couples the parts and its heat geodesics shortcut
(docs/studies/point_clouds.md, "Why the point clouds miss"). Two shapes rarely touch in the same
places, though. After a first map, a neighbour pair ``(i, j)`` of one cloud whose images on the
partner lie far apart, relative to how far apart ``i`` and ``j`` are, joins two places that the
partner keeps apart: a shortcut candidate. Leaving those pairs out of the surface neighbourhoods
(:func:`cutting`: of the Laplacian's one rings and of the heat method's tangent gradients) and
rebuilding the Laplacian, eigenbasis and heat geodesics gives a repaired shape
(:class:`RepairedCloud`) to match again.

Distances on the partner are Euclidean: its own shortcuts make its heat geodesics unreliable
exactly where they would be needed, and two images far apart in space are far apart on the
surface too. docs/studies/pcpair10.md has the measurements.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from corrkit.shape import Shape

#: A neighbour pair is a shortcut candidate when its images on the partner lie more than this
#: many partner spacings apart per own spacing of the pair (:func:`stretched_pairs`).
STRETCH = 8.0
#: Neighbours examined per point (those of the point-cloud Laplacian).
NEIGHBOURS = 30


def cut_mask(idx: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Which neighbours ``idx (n, k)`` of their row's point form one of the pairs ``cut (m, 2)``
    (either order), ``(n, k)`` bool."""
    cut = np.asarray(cut, dtype=np.int64).reshape(-1, 2)
    n = max(int(idx.max(initial=0)), int(cut.max(initial=0)), len(idx) - 1) + 1
    keys = np.unique(np.concatenate([cut[:, 0] * n + cut[:, 1], cut[:, 1] * n + cut[:, 0]]))
    return np.isin(np.arange(len(idx), dtype=np.int64)[:, None] * n + idx, keys)


@contextmanager
def cutting(cut: np.ndarray) -> Iterator[None]:
    """Within the block, :func:`corrkit.pointcloud.surface_neighbours` (the Laplacian's one rings,
    the tangent gradients) never keeps the point pairs ``cut (m, 2)``."""
    from corrkit import pointcloud

    original = pointcloud.surface_neighbours

    def without_cut(P, normals, k, max_tilt=None):
        dist, idx, keep = original(P, normals, k, max_tilt)
        return dist, idx, (keep & ~cut_mask(idx, cut)) if len(cut) else keep

    pointcloud.surface_neighbours = without_cut
    try:
        yield
    finally:
        pointcloud.surface_neighbours = original


def stretched_pairs(points: np.ndarray, images: np.ndarray, partner_spacing: float, stretch: float = STRETCH,
                    k: int = NEIGHBOURS) -> np.ndarray:
    """Neighbour pairs of ``points (n, 3)`` that a map stretches: ``(m, 2)`` with ``i < j``.

    ``images (n, 3)`` are the points' images on the partner. A pair of ``k`` nearest neighbours is
    stretched when ``|img_i - img_j| / h_partner > stretch * max(|p_i - p_j| / h, 1)``, with ``h``
    the points' mean spacing (:func:`corrkit.pointcloud.mean_spacing`) and ``h_partner`` the
    partner's (``partner_spacing``).
    """
    from corrkit.pointcloud import knn, mean_spacing

    points = np.asarray(points, dtype=np.float64)
    images = np.asarray(images, dtype=np.float64)
    dist, idx = knn(points, k)
    h = mean_spacing(points)
    far = np.linalg.norm(images[idx] - images[:, None, :], axis=2) / float(partner_spacing)
    bad = far > float(stretch) * np.maximum(dist / h, 1.0)
    rows = np.repeat(np.arange(len(points)), idx.shape[1])[bad.ravel()]
    cols = idx.ravel()[bad.ravel()]
    pairs = np.stack([np.minimum(rows, cols), np.maximum(rows, cols)], axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else np.zeros((0, 2), dtype=np.int64)


def region_pairs(points: np.ndarray, normals: np.ndarray, images: np.ndarray, partner_spacing: float,
                 stretch: float = STRETCH, radius: float = 3.0, max_tilt: float = 0.3, min_dot: float = 0.5,
                 k: int = NEIGHBOURS) -> np.ndarray:
    """Neighbour pairs across a contact region, ``(m, 2)`` with ``i < j``.

    The region: every point within ``radius`` mean spacings of a point of a
    :func:`stretched_pairs` pair. Inside it, every pair of ``k`` nearest neighbours (both ends in
    the region) whose direction leaves either tangent plane by more than ``max_tilt`` (a sine), or
    whose normals' dot product is under ``min_dot``, is cut: a cut of the pairs that look like
    crossings, wherever the partner says there is a contact nearby.
    """
    from scipy.spatial import cKDTree

    from corrkit.pointcloud import knn, mean_spacing, unit_normals

    points = np.asarray(points, dtype=np.float64)
    seeds = np.unique(stretched_pairs(points, images, partner_spacing, stretch, k))
    if not len(seeds):
        return np.zeros((0, 2), dtype=np.int64)
    inside = cKDTree(points[seeds]).query(points)[0] < radius * mean_spacing(points)
    dist, idx = knn(points, k)
    N = unit_normals(normals)
    E = (points[idx] - points[:, None, :]) / np.maximum(dist, 1e-300)[..., None]
    tilt = np.maximum(np.abs(np.einsum("nkd,nd->nk", E, N)), np.abs(np.einsum("nkd,nkd->nk", E, N[idx])))
    crossing = (tilt > max_tilt) | (np.einsum("nd,nkd->nk", N, N[idx]) < min_dot)
    bad = inside[:, None] & inside[idx] & crossing
    rows = np.repeat(np.arange(len(points)), idx.shape[1])[bad.ravel()]
    cols = idx.ravel()[bad.ravel()]
    return np.unique(np.stack([np.minimum(rows, cols), np.maximum(rows, cols)], axis=1), axis=0)


class RepairedCloud(Shape):
    """A point-cloud :class:`~corrkit.shape.Shape` whose Laplacian leaves out the point pairs ``cut``.

    Everything else (positions, normals, file indices, name) is ``base``'s; the eigenbasis cache
    key names the cut, and the heat geodesics of the repaired Laplacian leave the pairs out of the
    tangent gradients too.
    """

    def __init__(self, base: Shape, cut: np.ndarray):
        if not base.is_point_cloud:
            raise ValueError("only point clouds are repaired")
        super().__init__(base.vertices, None, base.name, base.path, base.clean_to_file, base.file_to_clean,
                         base.cleaning_report, normals=base._given_normals, laplacian=base.laplacian_choice)
        self.removed = base.removed
        self.__dict__["normals"] = base.normals  # the same (estimated) normals, not estimated again
        self.cut = np.asarray(cut, dtype=np.int64).reshape(-1, 2)
        self.base = base

    @cached_property
    def content_key(self) -> str:
        """The base shape's key and the cut pairs."""
        digest = hashlib.sha1(np.ascontiguousarray(self.cut).tobytes()).hexdigest()[:12]
        return f"{self.base.content_key}-cut{len(self.cut)}-{digest}"

    @cached_property
    def laplacian(self) -> tuple[sp.csr_matrix, sp.spmatrix]:
        """The base construction without the cut pairs. The heat geodesics that IFM's landmark term
        uses (:func:`corrkit.constraints.landmark_distances`) are built here too, without them."""
        from corrkit import constraints
        from corrkit.pointcloud import PointCloudGeodesics, shape_point_cloud_laplacian

        with cutting(self.cut):
            W, A = shape_point_cloud_laplacian(self.vertices, self.normals,
                                               given_normals=self._given_normals is not None)
            solver = PointCloudGeodesics(self.vertices, self.normals, W, A)
        constraints._geodesic_cache[self] = {"solver": solver, "rows": OrderedDict()}
        return W, A


def source_images(source: Shape, target: Shape, C: np.ndarray) -> np.ndarray:
    """For every source vertex, the target vertex it maps to, ``(m,)``, from ``C`` (``k_N x k_M``,
    target coefficients of source functions): the target vertex ``j`` nearest to source vertex
    ``i`` in ``|(Phi_N C)[j] - Phi_M[i]|``."""
    from scipy.spatial import cKDTree

    kN, kM = np.shape(C)
    phi_M = source.eigenbasis(kM)[1]
    phi_N = target.eigenbasis(kN)[1]
    return cKDTree(phi_N @ C).query(phi_M)[1]


def repair_pair(source: Shape, target: Shape, p2p: np.ndarray, C: np.ndarray | None = None,
                stretch: float = STRETCH, source_map: np.ndarray | None = None,
                region: bool = False) -> tuple[Shape, Shape]:
    """Both shapes of a matched pair with the shortcuts their partner reveals cut (point clouds
    only; a mesh comes back as it is).

    ``p2p (n,)`` is the first map (target vertex -> source vertex); the source's images come from
    ``source_map (m,)`` (source vertex -> target vertex) if given, else from ``C``
    (:func:`source_images`). ``region``: cut :func:`region_pairs` instead of the stretched pairs.
    """
    from corrkit.pointcloud import mean_spacing

    new_target, new_source = target, source
    if target.is_point_cloud:
        images, h = source.vertices[p2p], mean_spacing(source.vertices)
        cut = (region_pairs(target.vertices, target.normals, images, h, stretch) if region
               else stretched_pairs(target.vertices, images, h, stretch))
        new_target = RepairedCloud(target, cut)
    if source.is_point_cloud:
        if source_map is None:
            if C is None:
                raise ValueError("the source's images need source_map or C")
            source_map = source_images(source, target, C)
        images, h = target.vertices[source_map], mean_spacing(target.vertices)
        cut = (region_pairs(source.vertices, source.normals, images, h, stretch) if region
               else stretched_pairs(source.vertices, images, h, stretch))
        new_source = RepairedCloud(source, cut)
    return new_source, new_target
