"""Dirichlet-energy-aware steps: the extra pointwise terms that follow IFM's Algorithm 1 by default.

Our extension of IFM (chosen on FAUST_r training pairs, see docs/ifm.md). At the final basis size,
each smooth step matches, for every target vertex j, the joint embedding

    [Phi_N (or Phi_N C*), w Y_s]   against   [Phi_M C*^T (or Phi_M), w U_M]

where ``U_M`` are the source's unit-area positions (:attr:`corrkit.shape.Shape.unit_vertices`),
``Y_s = (A_N + t W_N)^{-1} A_N U_M[p2p]`` is the heat-smoothed image of the current map (the
minimiser of ``||Y - U_M[p2p]||_A^2 + t E_D(Y)``, ``E_D`` the Dirichlet energy on N) and ``w``
scales the spatial term like the spectral rows (norm ~ ``sqrt(k)`` for the unit-area bases). A map
whose image is already smooth keeps its matches; an outlier is pulled towards where its
neighbours' images lie. Everything is computed on the unit-area shapes (positions, mass, heat
time, neighbourhoods), so the steps do not depend on the units or placement of either mesh.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .shape import Shape
    from .sinkhorn import Candidates


def heat_smoother(target: Shape, time_factor: float = 1.0,
                  length: float | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """``f (n, c) -> (A_N + t W_N)^{-1} A_N f`` with ``t = time_factor * h^2``, factorised once.

    Computed on the unit-area target (``A_N`` is :attr:`~corrkit.shape.Shape.mass`): ``h`` is
    ``length`` if given, in unit-area lengths (user lengths times ``target.scale``), else the
    target's mean edge length. The operator is the same for the mesh in any units (with ``h`` the
    mean edge length in the user's units and ``A_N`` its own areas it is identical), and it is
    linear, so ``f`` may be in any units. On a mesh with boundary, the boundary vertices keep their
    values (Dirichlet) and only the interior is smoothed. Public: also a building block for
    smoothing any per-vertex signal on a mesh.
    """
    import scipy.sparse as sp

    from .geometry import boundary_vertices
    from .spectral import spd_lu

    W = target.laplacian[0]
    h = target.mean_edge_length * target.scale if length is None else float(length)
    t = float(time_factor) * h ** 2
    S = (sp.diags(target.mass) + t * W).tocsr()
    mass = target.mass[:, None]
    # Open surfaces: with a free (Neumann) boundary, heat smoothing pulls the boundary inwards and
    # the spatial term then drags matches off it (measured on the bundled strip: 0.0066 vs 0.0046).
    # Fix the boundary values instead: the minimiser of ||Y - X||_A^2 + t E_D(Y) with Y = X there.
    # On a closed surface "inner" is every vertex and this is the plain implicit heat step.
    on_boundary = np.zeros(len(target.mass), dtype=bool)
    on_boundary[boundary_vertices(target.faces, len(target.mass))] = True
    inner = ~on_boundary
    if not inner.any():  # e.g. a strip one triangle wide: every vertex is held, nothing to smooth
        return lambda f: np.array(f, dtype=np.float64, copy=True)
    S_inner = S[inner]
    # One sparse LU per run (at 150k: 4.3 s, then ~0.3 s per solve; Jacobi-CG needed ~170 products
    # per column to 1e-12 and was slower overall).
    lu = spd_lu(S_inner[:, inner])
    S_cross = S_inner[:, on_boundary]

    def solve(f: np.ndarray) -> np.ndarray:
        f = np.asarray(f, dtype=np.float64)
        out = np.array(f, copy=True)
        out[inner] = lu.solve((mass * f)[inner] - S_cross @ f[on_boundary])
        return out

    return solve


@dataclass
class SmoothTerms:
    """Per-run data of the smooth steps: the heat smoother and, for the local search, source neighbourhoods.

    ``weight``: the spatial term's weight ``w`` (30); ``candidates``: how many source vertices near
    each smoothed image a match is searched among (0: all of them).
    """

    source: object
    target: object
    weight: float
    smooth: Callable[[np.ndarray], np.ndarray]
    source_tree: object | None = None  # cKDTree of the source vertices
    neighbourhoods: np.ndarray | None = None  # (m, c): each source vertex's c nearest source vertices

    @classmethod
    def build(cls, source: Shape, target: Shape, weight: float, heat_time: float, candidates: int) -> SmoothTerms:
        """Factorise the smoother and, with ``candidates``, the source neighbourhoods (once per run)."""
        # Heat smoothing shrinks the image by ~t x curvature, and that bias must stay below the
        # source's sampling (the precision of a match): t is measured in squared edges of the finer
        # mesh, both edge lengths taken on the unit-area shapes.
        length = min(target.mean_edge_length * target.scale, source.mean_edge_length * source.scale)
        smooth = heat_smoother(target, heat_time, length)
        if not candidates:
            return cls(source, target, float(weight), smooth)
        from scipy.spatial import cKDTree

        tree = cKDTree(source.unit_vertices)
        c = min(int(candidates), source.n_vertices, target.n_vertices)
        return cls(source, target, float(weight), smooth, tree,
                   tree.query(source.unit_vertices, c)[1].reshape(-1, c))

    def terms(self, dense: np.ndarray, k_N: int) -> tuple[tuple[np.ndarray, np.ndarray], Candidates | None]:
        """``((extra target rows (n, 3), extra source rows (m, 3)), candidates or None)`` for map ``dense``.

        ``dense (n,)`` is the current target -> source map on all vertices, ``k_N`` the target basis
        size of the spectral rows the terms are appended to.
        """
        source = self.source
        U = source.unit_vertices
        Ys = self.smooth(U[dense])
        w = self.weight * np.sqrt(k_N)  # the unit-area spectral rows have norm ~ sqrt(k)
        extra = (w * Ys, w * U)
        if self.source_tree is None:
            return extra, None
        from scipy.spatial import cKDTree

        from .threads import thread_budget_size

        # Local search: the best matches of the weighted joint embedding lie near the smoothed
        # image in space, so a target vertex's candidates are the neighbourhood of the source
        # vertex nearest to its smoothed image. The reverse search (source vertices no target
        # vertex reached) looks among the target vertices whose smoothed images are nearest.
        c = self.neighbourhoods.shape[1]
        nearest = self.source_tree.query(Ys, 1, workers=thread_budget_size())[1]
        image_tree = cKDTree(Ys)
        candidates = (self.neighbourhoods[nearest],
                      lambda need, tree=image_tree: tree.query(U[need], c)[1].reshape(-1, c))
        return extra, candidates


_TERMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def cached_terms(source: Shape, target: Shape, weight: float, heat_time: float, candidates: int) -> SmoothTerms:
    """:meth:`SmoothTerms.build`, cached per (source, target) Shape objects and settings.

    The factorisation and the kd-trees depend only on the shapes, so a re-match after a landmark
    edit reuses them.
    """
    per_target = _TERMS.setdefault(target, weakref.WeakKeyDictionary())
    entry = per_target.setdefault(source, {})
    key = (float(weight), float(heat_time), int(candidates))
    if key not in entry:
        entry[key] = SmoothTerms.build(source, target, weight, heat_time, candidates)
    return entry[key]
