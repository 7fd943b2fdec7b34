"""Partial matching: one shape is a part of the other (a partial scan, a cut, holes).

Rodolà et al., "Partial functional correspondence", CGF 2017 (PFM): when a shape ``P`` is a part of
a full shape ``F`` with area ratio ``r = area(P) / area(F) < 1``, the first ``k`` eigenfunctions of
``P`` correspond to about the first ``k / r`` of ``F`` (Weyl's law: ``lambda_i ~ 4 pi i / area``),
so the functional map has a *slanted* diagonal of slope ``1 / r``, and only the part of ``F`` under
an indicator ``eta`` (area ``r area(F)``) has a counterpart.

Conventions (:mod:`corrkit.maps`): M = source, N = target, ``p2p[j]`` the source vertex of target
vertex j, ``C`` is ``(k_N, k_M)``. A *partial target* (N part of M) gives a complete map, each target
vertex matched; a *partial source* (M part of N) leaves target vertices with no counterpart, marked
``-1`` in ``p2p`` (and in every file written from it).

How a user asks (the ``partial`` parameter of the ``fmap`` initialiser, ``ifm`` and ``zoomout``):
``off``; ``source`` / ``target`` (that shape is the part); ``auto`` (default) detects it
(:func:`detect_partiality`): the smaller shape has under :data:`AUTO_AREA_RATIO` of the other's area
*and* clearly more boundary, so two complete shapes of different sizes (closed, or with the same
openings) are never taken for a part. A mesh whose boundary alone is much longer than the other's
(:data:`AUTO_BOUNDARY_ALONE`, each over the square root of its own area) while the other is closed
is a part whatever the areas: a cut of a larger body can have the area of the complete smaller
one. A pair with a point cloud is matched as complete unless the user names the part: a sampled
surface's boundary cannot be told from its thin parts (closed FAUST_r vertex clouds show 400-530
boundary points, in clusters of about 100 at the hands, as many as a plane cut's boundary), so
``auto`` warns instead of guessing (a given ``partial_ratio`` does not name the part either: the note
says it was not used). ``partial_ratio`` overrides the measured area ratio (for shapes given in
different units).

The spectral data of a partial pair are used in one common scale, the full shape's unit area
(:class:`CommonScale`), so eigenvalues and areas of the two shapes compare.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PARTIAL_MODES = ("auto", "off", "source", "target")
#: ``auto``: the smaller shape is a part when its area is below this fraction of the other's ...
AUTO_AREA_RATIO = 0.9
#: ... and its boundary is longer than the other's by this many sqrt(area(full)).
AUTO_BOUNDARY = 0.15
#: Otherwise (similar areas, or the shape with the boundary is the larger: a cut of a larger body)
#: a mesh is a part when its boundary, over the square root of its own area, exceeds the other's by
#: this much. On 100 FAUST_r training pairs the complete pairs differ by at most 0.019, the plane
#: and hole cuts by at least 0.94 (``benchmarks/partial_detection_study.py``).
AUTO_BOUNDARY_ALONE = 0.5
#: ... provided the other shape is closed or nearly so (its boundary under this many square roots of
#: its own area): two open surfaces of different outlines (a square and a strip) are not told apart
#: by their boundaries, so such pairs are left to the area test.
AUTO_CLOSED_BOUNDARY = 0.1
#: The smallest area ratio a part is matched with. Below it a part is too small for its functions
#: to be read off the full shape's (and ``k / ratio`` eigenpairs would be thousands); a smaller
#: measured or read-off ratio is raised to it.
MIN_RATIO = 0.25
#: Relative floor of the Sinkhorn marginal outside the part (marginals must stay positive).
MARGINAL_FLOOR = 1e-3


@dataclass(frozen=True)
class Partiality:
    """Which shape is the part (``side``: ``source`` or ``target``) and its area ratio ``ratio``.

    ``ratio`` is kept within ``[MIN_RATIO, 1]``.
    """

    side: str
    ratio: float

    def __post_init__(self) -> None:
        # A ratio read off a poor start map can be tiny; the part's functions would then be read off
        # thousands of the full shape's (a 5k cloud once asked ARPACK for 1,389 eigenpairs).
        object.__setattr__(self, "ratio", float(min(max(self.ratio, MIN_RATIO), 1.0)))

    def full_size(self, k_part: int, available: int | None = None) -> int:
        """Basis size on the full shape matching ``k_part`` functions of the part: ``ceil(k_part / ratio)``."""
        k = int(math.ceil(k_part / self.ratio - 1e-9))
        return k if available is None else min(k, int(available))

    def sizes(self, k: int, available: int | None = None) -> tuple[int, int]:
        """``(k_N, k_M)`` for ``k`` functions on the part."""
        full = self.full_size(k, available)
        return (full, k) if self.side == "source" else (k, full)

    def split(self, source, target):
        """``(part, full)`` of the pair."""
        return (source, target) if self.side == "source" else (target, source)


def boundary_length(shape) -> float:
    """Length of a shape's boundary, in the shape's units.

    Meshes: the total length of edges used by one triangle. Point clouds: the number of points on
    the boundary (:func:`corrkit.pointcloud.boundary_points`) times the mean spacing.
    """
    if shape.is_point_cloud:
        from .pointcloud import boundary_points

        return float(boundary_points(shape.vertices, shape.normals).sum()) * shape.mean_edge_length
    from .geometry import edge_counts

    E, counts = edge_counts(shape.faces)
    E = E[counts == 1]
    return float(np.linalg.norm(shape.vertices[E[:, 0]] - shape.vertices[E[:, 1]], axis=1).sum())


def detect_partiality(source, target, mode: str = "auto", ratio: float | None = None) -> Partiality | None:
    """The :class:`Partiality` of a pair, or None for a complete pair (see the module docstring).

    ``mode`` is one of :data:`PARTIAL_MODES`; ``ratio`` (0 < ratio <= 1) replaces the area ratio
    measured in the shapes' units.
    """
    from .errors import ParameterError

    if mode not in PARTIAL_MODES:
        raise ParameterError(f"unknown partial mode {mode!r}", fix=f"Choose one of {', '.join(PARTIAL_MODES)}.")
    if mode == "off":
        return None
    if ratio is not None and not 0 < float(ratio) <= 1:
        raise ParameterError(f"partial_ratio must be in (0, 1], got {ratio}",
                             fix="Give the part's area as a fraction of the full shape's, e.g. 0.7.")
    a_s, a_t = float(source.area), float(target.area)
    if mode in ("source", "target"):
        part, full = (a_s, a_t) if mode == "source" else (a_t, a_s)
        measured = ratio if ratio is not None else part / full
        return Partiality(mode, float(measured))  # kept within [MIN_RATIO, 1] by Partiality
    side = "source" if a_s < a_t else "target"
    measured = min(a_s, a_t) / max(a_s, a_t)
    if measured >= AUTO_AREA_RATIO and ratio is None:
        return _part_by_boundary(source, target, ratio)
    if source.is_point_cloud or target.is_point_cloud:
        import warnings

        from .errors import ShapeWarning

        warnings.warn(ShapeWarning(_point_cloud_note(measured, side, ratio)), stacklevel=2)
        return None
    part, full = (source, target) if side == "source" else (target, source)
    extra = (boundary_length(part) - boundary_length(full)) / math.sqrt(max(full.area, 1e-300))
    if extra < AUTO_BOUNDARY:
        return _part_by_boundary(source, target, ratio)
    return Partiality(side, float(ratio if ratio is not None else measured))


def _point_cloud_note(measured: float, side: str, ratio: float | None) -> str:
    """Why ``auto`` matched a pair with a point cloud as complete, and how to name the part.

    With a given ``ratio`` the user thinks the pair is partial, but not which shape is the part, and the
    areas cannot say (the ratio is there for shapes in other units): the note names the ratio, not used."""
    where = "corrkit match --set init.partial=...; in the app, the initial map's partial field in the Pipeline panel"
    if ratio is not None:
        return (f"partial_ratio {float(ratio):g} was given, but with a point cloud partial=auto cannot tell which "
                "shape is the part, so the pair is matched as complete and the ratio is not used; set "
                f"partial=source or partial=target to match it as a part ({where})")
    return (f"one shape has {math.floor(1000 * measured) / 10:.1f} % of the other's area (under "
            f"{100 * AUTO_AREA_RATIO:.0f} %), but with a point cloud a part cannot be told from a smaller "
            f"complete shape, so the pair is matched as complete; if the {side} is a partial scan, set "
            f"partial={side} (corrkit match --set init.partial={side}; in the app, the initial map's partial "
            "field in the Pipeline panel)")


def _part_by_boundary(source, target, ratio: float | None) -> Partiality | None:
    """The part of a mesh pair told by its boundary alone (:data:`AUTO_BOUNDARY_ALONE`, against a closed
    shape, :data:`AUTO_CLOSED_BOUNDARY`), or None.

    For pairs the area test leaves undecided: a cut of a larger body can have as much area as the
    complete smaller one. The ratio is the part's area over the full shape's (``ratio`` when given),
    which :class:`Partiality` keeps within ``[MIN_RATIO, 1]`` (the part may be the larger shape, e.g.
    in other units) and a landmark start re-reads off its map.
    """
    if source.is_point_cloud or target.is_point_cloud:
        return None
    b_s = boundary_length(source) / math.sqrt(max(float(source.area), 1e-300))
    b_t = boundary_length(target) / math.sqrt(max(float(target.area), 1e-300))
    if abs(b_s - b_t) < AUTO_BOUNDARY_ALONE or min(b_s, b_t) >= AUTO_CLOSED_BOUNDARY:
        return None
    side = "source" if b_s > b_t else "target"
    part, full = (source, target) if side == "source" else (target, source)
    return Partiality(side, float(ratio if ratio is not None else part.area / full.area))


def partiality_of(source, target, init, mode: str, ratio: float | None) -> Partiality | None:
    """A refiner's partiality: the initial map's when ``mode`` is ``auto`` and it decided, else detected.

    With ``mode`` naming the initial map's side and no ``ratio``, the initial map's ratio (given,
    or estimated by its start) is kept too.
    """
    found = None if init is None else init.info.get("partial", False)
    if mode == "auto" and found is not False:
        return None if found is None else Partiality(found["side"], float(found["ratio"]))
    if found and ratio is None and mode == found.get("side"):
        return Partiality(found["side"], float(found["ratio"]))
    return detect_partiality(source, target, mode, ratio)


# ---------------------------------------------------------------------------------------------
# One scale for both shapes
# ---------------------------------------------------------------------------------------------


class CommonScale:
    """A shape whose spectral data are expressed in a reference area (the full shape's).

    ``mass`` sums to ``area(shape) / reference_area`` and ``eigenbasis`` is orthonormal for it (the
    eigenvalues those of the shape with areas in that unit), whatever normalisation the wrapped
    :class:`~corrkit.shape.Shape` uses; ``area``, ``scale`` and ``unit_vertices`` are in that unit
    too (so landmark features and smooth steps measure lengths alike on both shapes); every other
    attribute is the shape's.
    """

    def __init__(self, shape, reference_area: float):
        self._shape = shape
        own = float(np.asarray(shape.mass).sum())
        user = float(shape.laplacian[1].diagonal().sum())
        self._factor = (own / user) * float(reference_area)  # shape.mass = factor * common mass
        self._reference = float(reference_area)

    def __getattr__(self, name):
        return getattr(self._shape, name)

    @property
    def shape(self):
        """The wrapped shape."""
        return self._shape

    @property
    def mass(self) -> np.ndarray:
        """Vertex areas in units of the reference area."""
        return self._shape.mass / self._factor

    @property
    def area(self) -> float:
        """The reference area: lengths on both shapes of a pair are measured in units of its root."""
        return self._reference

    @property
    def scale(self) -> float:
        """``1 / sqrt(reference area)`` (:attr:`corrkit.shape.Shape.scale` in the common unit)."""
        return 1.0 / math.sqrt(self._reference)

    @property
    def unit_vertices(self) -> np.ndarray:
        """Positions centred on the shape's centroid, in units of ``sqrt(reference area)``."""
        V = self._shape.vertices
        return (V - (self._shape.mass @ V)) * self.scale

    def eigenbasis(self, k: int, use_cache: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The shape's eigenpairs rescaled to the reference area."""
        evals, evecs = self._shape.eigenbasis(k, use_cache)
        return evals * self._factor, evecs * math.sqrt(self._factor)


def common_scale(source, target, partiality: Partiality):
    """``(source, target)`` as :class:`CommonScale` shapes in the full shape's unit area.

    The full shape is scaled to unit area and the part to area ``partiality.ratio``: with the
    measured ratio the two shapes keep their relative size, with a given (or estimated) one the part
    is rescaled to it (shapes in different units, or bodies of different sizes: a part that is 70 %
    of a body 20 % smaller than the full shape is not 56 % of the full shape's area).
    """
    part, full = partiality.split(source, target)
    ref_full = float(full.area)
    ref_part = float(part.area) / float(partiality.ratio)
    ref_s, ref_t = (ref_part, ref_full) if partiality.side == "source" else (ref_full, ref_part)
    return CommonScale(source, ref_s), CommonScale(target, ref_t)


# ---------------------------------------------------------------------------------------------
# The part indicator
# ---------------------------------------------------------------------------------------------


class PartIndicator:
    """The part of the full shape that has a counterpart, from where the current map lands.

    :meth:`update` takes the mass that the part's points put on the full shape's vertices, smooths
    it by a heat step of ``heat_time`` squared mean edge lengths (so the indicator is a region, not
    a scatter of hit vertices: the perimeter term of PFM), and keeps the vertices of highest density
    up to ``ratio`` of the full shape's area.
    """

    def __init__(self, full, ratio: float, heat_time: float = 4.0):
        import scipy.sparse as sp

        from .spectral import spd_lu

        self.ratio = float(ratio)
        W, A = full.laplacian
        self.area = np.asarray(A.diagonal(), dtype=np.float64)
        t = float(heat_time) * full.mean_edge_length ** 2
        self._lu = spd_lu((sp.diags(self.area) + t * W).tocsc())
        self.mask = np.ones(len(self.area), dtype=bool)

    def update(self, hits: np.ndarray) -> np.ndarray:
        """New indicator (bool over the full shape's vertices) from ``hits (n_full,)`` landed mass."""
        # (A + t W) u = A (hits / area): u is the heat-smoothed density of the landed mass
        density = self._lu.solve(np.asarray(hits, dtype=np.float64))
        order = np.argsort(-density, kind="stable")
        cum = np.cumsum(self.area[order])
        count = int(np.searchsorted(cum, self.ratio * cum[-1])) + 1
        mask = np.zeros(len(self.area), dtype=bool)
        mask[order[:count]] = True
        self.mask = mask
        return mask

    def weights(self, idx: np.ndarray | None = None) -> np.ndarray:
        """The indicator as positive marginal weights (``1`` inside, :data:`MARGINAL_FLOOR` outside)."""
        m = self.mask if idx is None else self.mask[idx]
        return np.where(m, 1.0, MARGINAL_FLOOR)


def slanted_mask(k_rows: int, k_cols: int, slope: float) -> np.ndarray:
    """Squared distance of entry ``(i, j)`` from the line ``i = slope * j``, relative to the matrix size.

    The penalty of PFM's slanted-diagonal structure (``slope = k_N / k_M`` of the pair's sizes).
    """
    i = np.arange(k_rows)[:, None]
    j = np.arange(k_cols)[None, :]
    return ((i - slope * j) ** 2 / (1.0 + slope**2)) / max(k_rows, k_cols) ** 2


def mark_unmatched(p2p: np.ndarray, indicator: np.ndarray | None) -> np.ndarray:
    """``p2p`` with ``-1`` at target vertices outside ``indicator`` (None: unchanged)."""
    if indicator is None:
        return p2p
    out = np.array(p2p, dtype=np.int64, copy=True)
    out[~np.asarray(indicator, dtype=bool)] = -1
    return out


def pairwise_distances(D: np.ndarray) -> np.ndarray:
    """The distances of every pair ``a < b`` of a square ``(m, m)`` matrix, in ``np.triu_indices`` order,
    each the mean of ``D[a, b]`` and ``D[b, a]`` (heat-method geodesics are not exactly symmetric)."""
    iu = np.triu_indices(len(D), 1)
    return 0.5 * (D[iu] + D.T[iu])


def map_area_ratio(part, full, part_idx: np.ndarray, full_idx: np.ndarray, samples: int = 24,
                   seed: int = 0, quantile: float = 0.5) -> float:
    """The part's area as a fraction of the full shape's, read off correspondences ``part_idx[c] <-> full_idx[c]``.

    Two bodies of different sizes (people, animals of one kind) make the measured area ratio wrong:
    a part holding 70 % of a body 25 % smaller in area than the full shape measures 53 %. A map
    gives the length scale ``s`` between them: the median over pairs of ``samples`` correspondences
    (farthest-point samples of their part vertices) of ``d_full / d_part`` (heat-method geodesics,
    :mod:`corrkit.evaluation`; pairs closer than a tenth of the largest distance are left out, their
    ratio is dominated by the map's error). The ratio is ``s^2 area(part) / area(full)``, clipped to
    ``[0.02, 1]``. Units cancel, so the shapes may be in any units. Cuts lengthen some geodesics on
    the part, so ``s`` and the ratio come out slightly low (on FAUST_r training cuts with the
    ground-truth map: 0.04 below the true fraction on average).
    """
    from .geodesics import geodesic_solver
    from .geometry import farthest_point_sampling

    part_idx = np.asarray(part_idx, dtype=np.int64)
    full_idx = np.asarray(full_idx, dtype=np.int64)
    measured = float(min(max(part.area / full.area, 0.02), 1.0))
    if len(part_idx) < 4:
        return measured
    chosen = farthest_point_sampling(part.vertices[part_idx], min(int(samples), len(part_idx)), seed)
    a, b = part_idx[chosen], full_idx[chosen]
    D_P = geodesic_solver(part, for_matching=True).distances(a)[:, a]
    D_F = geodesic_solver(full, for_matching=True).distances(b)[:, b]
    d_p, d_f = pairwise_distances(D_P), pairwise_distances(D_F)
    keep = d_p > 0.1 * d_p.max()
    if keep.sum() < 3:
        return measured
    s = float(np.quantile(d_f[keep] / d_p[keep], quantile))
    return float(min(max(s**2 * part.area / full.area, 0.02), 1.0))


# ---------------------------------------------------------------------------------------------
# The source region a map leaves without a counterpart
# ---------------------------------------------------------------------------------------------

#: A source vertex farther than this many image spacings from the map's image has no counterpart.
COUNTERPART_SPACINGS = 2.0
#: At most about twice this many image vertices measure the image's spacing.
SPACING_PROBES = 2000


def source_without_counterpart(p2p: np.ndarray, source_vertices: np.ndarray,
                               spacings: float = COUNTERPART_SPACINGS) -> np.ndarray:
    """Source vertices that no target vertex maps to or near: bool ``(m,)``.

    ``p2p (n,)`` target -> source (``-1``: no counterpart), ``source_vertices (m, 3)``. The map's
    *image* is the set of source vertices some target vertex maps to. It is a sample of the region
    the target covers, with holes where the map is not onto (a nearest-neighbour map hits about
    two thirds of the vertices of a region of the same resolution), so the region is the image
    dilated by ``spacings`` times its sampling spacing ``h`` (the median distance from an image
    vertex to the nearest other one: about one edge at equal resolutions, more when the target is
    coarser). A source vertex farther than ``spacings * h`` (Euclidean) from every image vertex is
    outside: for a partial *target* (a complete map of a part), the part of the source that was cut
    away, up to a band ``spacings * h`` wide along the cut. Everything is outside when nothing is
    matched; nothing is when every source vertex is hit.
    """
    from scipy.spatial import cKDTree

    V = np.asarray(source_vertices, dtype=np.float64)
    p2p = np.asarray(p2p, dtype=np.int64)
    image = np.unique(p2p[p2p >= 0])
    if len(image) == 0:
        return np.ones(len(V), dtype=bool)
    if len(image) == len(V):
        return np.zeros(len(V), dtype=bool)
    tree = cKDTree(V[image], balanced_tree=False, compact_nodes=False)  # built per displayed map: build fast
    # the spacing's median from at most ~4,000 image vertices (evenly strided: it is a median)
    probe = image[:: max(1, len(image) // SPACING_PROBES)]
    h = float(np.median(tree.query(V[probe], k=2)[0][:, 1])) if len(image) > 1 else 0.0
    outside = np.ones(len(V), dtype=bool)
    outside[image] = False
    rest = np.flatnonzero(outside)
    if h > 0:  # a bounded search: a vertex with no image vertex within the radius gets inf
        outside[rest] = ~np.isfinite(tree.query(V[rest], distance_upper_bound=spacings * h)[0])
    return outside
