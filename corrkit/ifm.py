"""Incremental functional maps with multiscale spectral manifold wavelets (IFM), and MWP.

Paper: Liu et al., "Incremental functional maps based on multiscale spectral manifold wavelets",
The Visual Computer 2022 (Algorithm 1, Eqs. 6, 11 and 13, section 5.3). MWP: Hu et al.,
"Efficient deformable shape correspondence via multiscale spectral manifold wavelets preservation",
CVPR 2021 (the same filtered update at a fixed basis size).

Conventions (corrkit.maps): M = source, N = target; ``p2p[j]`` is the source vertex of target
vertex j (the paper's ``P^T`` is our ``Pi``, n x m); ``C`` is ``(k_N, k_M) = Phi_N^+ Pi Phi_M``.

One iteration at sizes ``(k_N, k_M)`` (Algorithm 1, lines 5-7), with ``W`` the Meyer mask of
:func:`corrkit.wavelets.filter_mask` (``W * C = sum_l g_N,l C g_M,l``):

- pointwise map (line 5, Eq. 11): ``C* = W * C``; every target vertex j gets a source vertex by
  the fast Sinkhorn filter between the rows of ``Phi_N C*`` and ``Phi_M`` (``direction=
  "pushforward"``, the paper's Eq. 11) or between ``Phi_N`` and ``Phi_M C*^T`` (``"adjoint"``,
  ZoomOut's form); ``pointwise="nn"`` uses plain nearest neighbour instead;
- functional map (line 7, Eq. 13): ``C_k = W * (Phi_N^+ Pi Phi_M)`` at the new size.

``filter`` says where ``W`` is applied: ``"both"`` (the paper: Eq. 13 and the ``C*`` of Eq. 11),
``"fmap"`` (Eq. 13 only), ``"pointwise"`` (``C*`` only) or ``"off"`` (ZoomOut's update with the
chosen pointwise solver).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .maps import InitialMap, RefineState, nearest_neighbors
from .wavelets import filter_mask, meyer_frame

DIRECTIONS = ("adjoint", "pushforward")
FINAL_POINTWISE = ("auto", "same", "nn")
FILTERS = ("both", "fmap", "pointwise", "off")


@dataclass(frozen=True)
class PointwiseSolver:
    """Settings of the pointwise step: method, direction and fast-Sinkhorn-filter parameters.

    ``epsilon`` is relative to the mean cost on the kNN support (see :func:`corrkit.sinkhorn.sinkhorn`).
    """

    method: str = "sinkhorn"
    direction: str = "adjoint"
    knn: int = 10
    epsilon: float = 0.01
    iterations: int = 20
    tol: float = 0.0
    reverse: str = "uncovered"

    def __post_init__(self):
        if self.method not in ("sinkhorn", "nn"):
            raise ValueError(f"unknown pointwise method {self.method!r}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"unknown direction {self.direction!r}")


def embeddings(C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, direction: str) -> tuple[np.ndarray, np.ndarray]:
    """``(target rows X (n, d), source rows Y (m, d))`` compared by the pointwise step for ``C (k_N, k_M)``.

    ``pushforward`` (Eq. 11): ``X = Phi_N C``, ``Y = Phi_M``; ``adjoint`` (ZoomOut): ``X = Phi_N``,
    ``Y = Phi_M C^T``.
    """
    from .threads import matmul

    kN, kM = C.shape
    if direction == "pushforward":
        return matmul(phi_N[:, :kN], C), np.ascontiguousarray(phi_M[:, :kM])
    if direction == "adjoint":
        return np.ascontiguousarray(phi_N[:, :kN]), matmul(phi_M[:, :kM], C.T)
    raise ValueError(f"unknown direction {direction!r}")


def pointwise_map(
    C: np.ndarray, phi_M: np.ndarray, phi_N: np.ndarray, solver: PointwiseSolver = PointwiseSolver(),
    a: np.ndarray | None = None, b: np.ndarray | None = None,
) -> np.ndarray:
    """Pointwise map ``p2p (n,)`` (target -> source) from ``C (k_N, k_M)`` by ``solver``.

    ``a (n,)``/``b (m,)`` are the Sinkhorn marginals on target/source (None: uniform).
    """
    from .sinkhorn import fast_sinkhorn_filter

    X, Y = embeddings(C, phi_M, phi_N, solver.direction)
    if solver.method == "nn":
        return nearest_neighbors(X, Y)
    return fast_sinkhorn_filter(X, Y, solver.knn, solver.epsilon, solver.iterations, solver.tol, a, b, solver.reverse)


def ifm_schedule(k0: int, k_step: int, k_max: int) -> list[tuple[int, int]]:
    """Sizes ``(k_N, k_M)`` of Algorithm 1: ``k = k0, k0 + k_step, ..., k_max`` (k_max always last)."""
    if k_step < 1:
        raise ValueError("k_step must be >= 1")
    ks = list(range(int(k0), int(k_max) + 1, int(k_step)))
    if not ks:
        ks = [int(k_max)]
    elif ks[-1] != k_max:
        ks.append(int(k_max))
    return [(k, k) for k in ks]


def _count_below(evals: np.ndarray, value: float) -> int:
    """``max{i : lambda_i <= value}`` (1-based count), with a relative tie tolerance of 1e-9."""
    return max(1, int(np.searchsorted(evals, value * (1 + 1e-9) + 1e-300, side="right")))


def topological_schedule(
    evals_M: np.ndarray, evals_N: np.ndarray, k_ini: int, k_max: int, k_step: int = 1
) -> list[tuple[int, int]]:
    """Sizes ``(k_N, k_M)`` of the topological-noise variant (paper section 5.3).

    ``k_N`` runs from ``k_ini`` to ``k_max``; ``k_M`` from ``k_ini^M = max{i : lambda^M_i <=
    lambda^N_k_ini}`` to ``k_max^M = max{i : lambda^M_i <= lambda^N_k_max}`` (searched within the
    ``len(evals_M)`` eigenvalues given) by ``k_step`` (1 in the paper), and ``k_N`` grows uniformly
    (rounded) over the same number of iterations ``n_iter = (k_max^M - k_ini^M) / k_step + 1``. The
    paper writes ``<``; ``<=`` with a 1e-9 relative tolerance makes an exact isometry give
    ``k_M = k_N`` instead of depending on rounding.
    """
    evals_M = np.asarray(evals_M, dtype=np.float64)
    evals_N = np.asarray(evals_N, dtype=np.float64)
    if k_max > len(evals_N):
        raise ValueError(f"k_max={k_max} exceeds the {len(evals_N)} target eigenvalues given")
    kM_ini = _count_below(evals_M, evals_N[k_ini - 1])
    kM_max = max(kM_ini, _count_below(evals_M, evals_N[k_max - 1]))
    kM = list(range(kM_ini, kM_max + 1, int(k_step)))
    if kM[-1] != kM_max:
        kM.append(kM_max)
    kN = np.rint(np.linspace(k_ini, k_max, len(kM))).astype(int) if len(kM) > 1 else np.array([k_max])
    return [(int(a), int(b)) for a, b in zip(kN, kM, strict=True)]


def wavelet_energy(
    C: np.ndarray, p2p: np.ndarray, pinv_M: np.ndarray, pinv_N: np.ndarray,
    frame_M: np.ndarray, frame_N: np.ndarray, gram_M: np.ndarray | None = None,
) -> float:
    """Energy of Eq. (6): ``sum_l ||C g_M,l Phi_M^+ - g_N,l Phi_N^+ Pi||_F^2``.

    ``C`` is ``(k_N, k_M)``, ``p2p (n,)`` target -> source, ``pinv_M (k_M, m)`` and ``pinv_N (k_N,
    n)`` the pseudo-inverses (``Phi^T A`` for a full basis), ``frame_*`` the ``(L+1, k)`` kernel
    values; ``gram_M`` optionally ``pinv_M pinv_M^T`` precomputed (it does not depend on the map).
    Expanded into ``k x k`` products, so nothing of size ``k x m`` is formed per scale.
    """
    from .threads import matmul

    kN, kM = C.shape
    m = pinv_M.shape[1]
    p2p = np.asarray(p2p)
    # (Phi_N^+ Pi)^T (m, k_N): column j of Phi_N^+ added into row p2p[j]. The pseudo-inverses are
    # best passed as transposes of row-major (m, k) arrays (the gathers then read whole rows).
    Pi_T = sp.csr_matrix((np.ones(len(p2p)), (p2p, np.arange(len(p2p)))), shape=(m, pinv_N.shape[1]))
    Ht = np.asarray(Pi_T @ pinv_N.T)
    FFt = matmul(pinv_M, pinv_M.T) if gram_M is None else gram_M
    HFt = matmul(pinv_N, pinv_M.T[p2p])  # (Phi_N^+ Pi)(Phi_M^+)^T
    KMM = frame_M.T @ frame_M
    W = frame_N.T @ frame_M
    GN = np.einsum("lk,lk->k", frame_N, frame_N)
    first = float(np.einsum("ab,ab,ab->", C.T @ C, FFt, KMM))
    cross = float(np.einsum("ab,ab,ab->", HFt, C, W))
    last = float(GN @ np.einsum("ia,ia->a", Ht, Ht))
    return first - 2.0 * cross + last


class _WaveletPair:
    """Spectral data of a pair for the wavelet refiners (full or farthest-point-sampled)."""

    def __init__(self, source, target, kM_all: int, kN_all: int, samples: int | None, seed: int,
                 n_scales: int, marginals: str):
        from .refine import SpectralPair

        self.pair = SpectralPair(source, target, kM_all, samples, seed, k_max_N=kN_all)
        self.n_scales = int(n_scales)
        p = self.pair
        self.evals_M, self.evals_N = p.evals_M, p.evals_N
        self.sampled = p.sampled
        if marginals not in ("area", "uniform"):
            raise ValueError(f"unknown marginals {marginals!r}")
        area = marginals == "area"
        self.a_full = target.mass if area else None
        self.b_full = source.mass if area else None
        self.a = None if self.sampled else self.a_full
        self.b = None if self.sampled else self.b_full
        self._frames: dict[tuple, np.ndarray] = {}
        self._pinvs: dict[tuple, np.ndarray] = {}
        if not self.sampled:
            self._pinv_M = (source.mass[:, None] * p.full_M).T
            self._pinv_N = (target.mass[:, None] * p.full_N).T
        else:
            # Nested QR: the first k columns of Phi_s are Q[:, :k] R[:k, :k], so every truncation's
            # pseudo-inverse is a triangular solve (no SVD or lstsq per step).
            self._qr = {"M": np.linalg.qr(p.phi_M), "N": np.linalg.qr(p.phi_N)}

    def frame(self, which: str, k: int, lmax: float | None) -> np.ndarray:
        ev = (self.evals_M if which == "M" else self.evals_N)[:k]
        key = (which, k, lmax)
        if key not in self._frames:
            self._frames[key] = meyer_frame(ev, self.n_scales, lmax if lmax is not None else float(ev[-1]))
        return self._frames[key]

    def pinv_full(self, which: str, k: int) -> np.ndarray:
        """``Phi^T A`` of the full basis (all vertices)."""
        if not self.sampled:
            return self.pinv(which, k)
        key = ("full", which, k)
        if key not in self._pinvs:
            shape, phi = (self.pair.source, self.pair.full_M) if which == "M" else (self.pair.target, self.pair.full_N)
            self._pinvs[key] = (shape.mass[:, None] * phi[:, :k]).T
        return self._pinvs[key]

    def gram(self, which: str, k: int, full: bool = False) -> np.ndarray:
        """``Phi^+ Phi^+^T`` (``k x k``) of the working (or, with ``full``, the full) basis, cached."""
        key = ("gram", which, k, full or not self.sampled)
        if key not in self._pinvs:
            from .threads import matmul

            F = self.pinv_full(which, k) if full else self.pinv(which, k)
            self._pinvs[key] = matmul(F, F.T)
        return self._pinvs[key]

    def pinv(self, which: str, k: int) -> np.ndarray:
        if not self.sampled:
            return (self._pinv_M if which == "M" else self._pinv_N)[:k]
        key = (which, k)
        if key not in self._pinvs:
            from scipy.linalg import solve_triangular

            Q, R = self._qr[which]
            self._pinvs[key] = np.asfortranarray(solve_triangular(R[:k, :k], Q[:, :k].T))
        return self._pinvs[key]

    def fmap(self, p2p: np.ndarray, kM: int, kN: int) -> np.ndarray:
        """``C = Phi_N^+ Pi Phi_M`` (``k_N x k_M``) on the working vertices."""
        return self.pinv("N", kN) @ self.pair.phi_M[p2p, :kM]

    def fmap_reverse(self, rev: np.ndarray, kN: int, kM: int) -> np.ndarray:
        """``C' = Phi_M^+ Pi' Phi_N`` (``k_M x k_N``) of a source -> target map on the working vertices."""
        return self.pinv("M", kM) @ self.pair.phi_N[rev, :kN]


def _resize(C: np.ndarray, kN: int, kM: int) -> np.ndarray:
    out = np.zeros((kN, kM))
    a, b = min(kN, C.shape[0]), min(kM, C.shape[1])
    out[:a, :b] = C[:a, :b]
    return out


def _match(X: np.ndarray, Y: np.ndarray, solver: PointwiseSolver, a, b, candidates=None) -> np.ndarray:
    """Target rows ``X`` to source rows ``Y`` by the solver's method (directions already applied).

    ``candidates``: optional ``(fwd, rev)`` index arrays restricting the search (see
    :func:`corrkit.sinkhorn.knn_support`).
    """
    from .sinkhorn import fast_sinkhorn_filter, knn_among

    if solver.method == "nn":
        if candidates is not None:
            return knn_among(X, Y, candidates[0], 1)[0][:, 0]
        return nearest_neighbors(X, Y)
    return fast_sinkhorn_filter(X, Y, solver.knn, solver.epsilon, solver.iterations, solver.tol, a, b, solver.reverse,
                                candidates=candidates)


def smoothed_image(p2p: np.ndarray, source, target, time_factor: float = 1.0) -> np.ndarray:
    """Source coordinates pulled back by ``p2p`` and smoothed on the target, ``(n, 3)``.

    One implicit heat step ``(A_N + t W_N) Y = A_N V_M[p2p]`` with ``t = time_factor * h_N^2``
    (``h_N`` the target's mean edge length): the minimiser of ``||Y - V_M[p2p]||_A^2 + t E_D(Y)``,
    ``E_D`` the Dirichlet energy on N.
    """
    return heat_smoother(target, time_factor)(source.vertices[p2p])


def heat_smoother(target, time_factor: float = 1.0, length: float | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """``f (n, c) -> (A_N + t W_N)^{-1} A_N f`` with ``t = time_factor * h^2``, factorised once.

    ``h`` is ``length`` if given, else the target's mean edge length ``h_N``. On a mesh with
    boundary, the boundary vertices keep their values (Dirichlet) and only the interior is smoothed.
    """
    from .geometry import boundary_vertices
    from .spectral import spd_lu

    W, A = target.laplacian
    h = target.mean_edge_length if length is None else float(length)
    t = float(time_factor) * h ** 2
    S = (A + t * W).tocsr()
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
    # A sparse LU once per run (measured at 150k: 4.3 s, then ~0.3 s per solve; Jacobi-CG needed
    # ~170 products per column to 1e-12 and was slower overall).
    lu = spd_lu(S_inner[:, inner])
    S_cross = S_inner[:, on_boundary]

    def solve(f: np.ndarray) -> np.ndarray:
        f = np.asarray(f, dtype=np.float64)
        out = np.array(f, copy=True)
        out[inner] = lu.solve((mass * f)[inner] - S_cross @ f[on_boundary])
        return out

    return solve


def _smooth_setup(source, target, smooth_time: float, smooth_scale: str, candidates: int):
    """``(heat smoother, source kd-tree or None, source neighbourhoods (m, c) or None)`` of the smooth steps."""
    # Heat smoothing shrinks the image by ~t x curvature, and that bias must stay below the source's
    # sampling (the precision of a match): measure t in squared edges of the finer mesh by default.
    lengths = {"target": target.mean_edge_length, "source": source.mean_edge_length,
               "finer": min(target.mean_edge_length, source.mean_edge_length)}
    smooth = heat_smoother(target, smooth_time, lengths[smooth_scale])
    if not candidates:
        return smooth, None, None
    from scipy.spatial import cKDTree

    tree = cKDTree(source.vertices)
    c = min(int(candidates), source.n_vertices, target.n_vertices)
    # Each source vertex's c nearest source vertices, once per run.
    return smooth, tree, tree.query(source.vertices, c)[1].reshape(-1, c)


def _wavelet_iterations(
    source, target, init: InitialMap, schedule: list[tuple[int, int]], n_scales: int, filter: str,
    lmax: str, solver: PointwiseSolver, samples: int | None, seed: int, marginals: str,
    final_pointwise: str, kM_all: int | None = None, stop_when_fixed: bool = False, method: str = "ifm",
    bijective: bool = False, smooth_steps: int = 0, smooth_weight: float = 1.0, smooth_time: float = 1.0,
    filter_until: int | None = None, smooth_candidates: int = 0, smooth_scale: str = "finer",
) -> Iterator[RefineState]:
    """Shared loop of IFM and MWP over the sizes in ``schedule``; see the module docstring.

    ``bijective``: also keep the reverse map (source -> target) and its functional map ``C'``
    (``k_M x k_N``); each pointwise step then matches ``[Phi_N, Phi_N]`` against ``[Phi_M C*^T,
    Phi_M C'*]`` (the adjoint term plus the bijectivity term ``Pi Phi_M C' ~ Phi_N``), and the
    reverse map symmetrically. ``smooth_steps``: extra iterations at the final size on all vertices
    whose pointwise step also matches the smoothed image of the current map (:func:`smoothed_image`)
    against the source coordinates, weighted by ``smooth_weight`` (Dirichlet-energy-aware step);
    ``smooth_candidates > 0`` searches each of those matches only among that many source vertices
    nearest in space to the smoothed image (and back), instead of all of them. The heat time is
    ``smooth_time`` squared mean edge lengths of the ``smooth_scale`` mesh (``finer``, ``target``
    or ``source``).
    ``filter_until``: apply the wavelet filter only while the basis size is at most this (None:
    always), i.e. filter the coarse, noise-prone steps and leave the fine steps unfiltered.
    """
    from .maps import p2p_to_fmap

    if filter not in FILTERS:
        raise ValueError(f"unknown filter placement {filter!r}")
    if lmax not in ("current", "final"):
        raise ValueError(f"unknown lmax mode {lmax!r}")
    if final_pointwise not in FINAL_POINTWISE:
        raise ValueError(f"unknown final_pointwise {final_pointwise!r}")
    if smooth_scale not in ("finer", "target", "source"):
        raise ValueError(f"unknown smooth_scale {smooth_scale!r}")
    if final_pointwise == "auto":  # smooth steps re-solve with the main solver: a cheap start is enough
        final_pointwise = "nn" if int(smooth_steps) > 0 else "same"
    if bijective and solver.direction != "adjoint":
        raise ValueError("bijective=True is implemented for direction='adjoint' only")
    t0 = time.perf_counter()
    init_C = np.asarray(init.C, dtype=np.float64)
    kN_all = max(max(s[0] for s in schedule), init_C.shape[0])
    kM_all = max(kM_all or 0, max(s[1] for s in schedule), init_C.shape[1])
    wp = _WaveletPair(source, target, kM_all, kN_all, samples, seed, n_scales, marginals)
    if int(smooth_steps) > 0:
        from .threads import in_background

        # The smooth steps' per-run setup (a sparse LU, a kd-tree query) on the other core while
        # Algorithm 1 runs here (after the sampling, whose Python loop would contend for the GIL).
        smooth_setup = in_background(_smooth_setup, source, target, smooth_time, smooth_scale, int(smooth_candidates))
    pair = wp.pair
    kN_last, kM_last = schedule[-1]
    total_steps = len(schedule) + int(smooth_steps)  # the number of the last step planned
    fixed_lmax = {"M": float(wp.evals_M[kM_last - 1]), "N": float(wp.evals_N[kN_last - 1])}
    final_solver = solver if final_pointwise == "same" else PointwiseSolver("nn", solver.direction)

    def frames(kN: int, kM: int) -> tuple[np.ndarray, np.ndarray]:
        lN = fixed_lmax["N"] if lmax == "final" else None
        lM = fixed_lmax["M"] if lmax == "final" else None
        return wp.frame("N", kN, lN), wp.frame("M", kM, lM)

    def filtered(C: np.ndarray, where: tuple[str, ...], reverse: bool = False) -> np.ndarray:
        if filter not in where or (filter_until is not None and max(C.shape) > filter_until):
            return C
        if reverse:  # C' is (k_M, k_N): mask W^T
            fN, fM = frames(C.shape[1], C.shape[0])
            return filter_mask(fM, fN) * C
        fN, fM = frames(*C.shape)
        return filter_mask(fN, fM) * C

    def bases(dense: bool) -> tuple[np.ndarray, np.ndarray]:
        return (pair.full_M, pair.full_N) if dense or not wp.sampled else (pair.phi_M, pair.phi_N)

    def pointwise(C: np.ndarray, Crev: np.ndarray | None = None, dense: bool = False,
                  extra: tuple[np.ndarray, np.ndarray] | None = None, candidates=None,
                  use: PointwiseSolver | None = None) -> np.ndarray:
        phi_M, phi_N = bases(dense)
        Cf = filtered(C, ("both", "pointwise"))
        X, Y = embeddings(Cf, phi_M, phi_N, solver.direction)
        blocks_X, blocks_Y = [X], [Y]
        if Crev is not None:
            Crf = filtered(Crev, ("both", "pointwise"), reverse=True)
            blocks_X.append(phi_N[:, : Crf.shape[1]])
            blocks_Y.append(phi_M[:, : Crf.shape[0]] @ Crf)
        if extra is not None:
            blocks_X.append(extra[0])
            blocks_Y.append(extra[1])
        X, Y = (np.hstack(blocks_X), np.hstack(blocks_Y)) if len(blocks_X) > 1 else (X, Y)
        full = dense or not wp.sampled
        chosen = use or (final_solver if dense else solver)
        return _match(X, Y, chosen, wp.a_full if full else None, wp.b_full if full else None, candidates)

    def pointwise_reverse(Crev: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Source -> target map from ``C'`` (adjoint form) plus the bijectivity term with ``C``."""
        phi_M, phi_N = bases(False)
        Crf = filtered(Crev, ("both", "pointwise"), reverse=True)
        Cf = filtered(C, ("both", "pointwise"))
        X = np.hstack([phi_M[:, : Crf.shape[0]], phi_M[:, : Cf.shape[1]]])
        Y = np.hstack([phi_N[:, : Crf.shape[1]] @ Crf.T, phi_N[:, : Cf.shape[0]] @ Cf])
        return _match(X, Y, solver, wp.b, wp.a)

    def energy(C: np.ndarray, p2p: np.ndarray) -> float:
        kN, kM = C.shape
        fN, fM = frames(kN, kM)
        return wavelet_energy(C, p2p, wp.pinv("M", kM), wp.pinv("N", kN), fM, fN, wp.gram("M", kM))

    def make_state(step: int, C: np.ndarray, p2p: np.ndarray, seconds: float, final: bool,
                   Crev: np.ndarray | None = None, **info) -> RefineState:
        info.update(k_N=C.shape[0], k_M=C.shape[1], method=method, total_steps=total_steps)
        k = int(max(C.shape))
        e = energy(C, p2p)
        if not wp.sampled:
            return RefineState(step, k, C, e, seconds, final, info, _p2p=p2p)
        state = RefineState(step, k, C, e, seconds, final, info, _dense=lambda: pointwise(C, Crev, dense=True))
        info["p2p_samples"] = p2p
        return state

    kN0, kM0 = schedule[0]
    C = _resize(init_C, kN0, kM0)
    Crev = C.T.copy() if bijective else None
    p2p = pointwise(C, Crev)
    rev = pointwise_reverse(Crev, C) if bijective else None
    yield make_state(0, C, p2p, time.perf_counter() - t0, False, Crev)
    smooth_steps = int(smooth_steps)
    for step, (kN, kM) in enumerate(schedule, start=1):
        t0 = time.perf_counter()
        C = filtered(wp.fmap(p2p, kM, kN), ("both", "fmap"))
        if bijective:
            Crev = filtered(wp.fmap_reverse(rev, kN, kM), ("both", "fmap"), reverse=True)
        new = pointwise(C, Crev)
        if bijective:
            rev = pointwise_reverse(Crev, C)
        final = step == len(schedule) or (stop_when_fixed and np.array_equal(new, p2p))
        changed = int(np.count_nonzero(new != p2p))
        p2p = new
        last = final and not smooth_steps
        state = make_state(step, C, p2p, 0.0, last, Crev, changed=changed)
        if last and wp.sampled:
            state.p2p  # noqa: B018 - dense recovery (Algorithm 1, line 9) timed in the last step
        state.seconds = time.perf_counter() - t0
        yield state
        if final:
            break
    if not smooth_steps:
        return
    # Dirichlet-aware steps at the final size, on all vertices.
    t0 = time.perf_counter()
    dense = state.p2p
    full_M, full_N = pair.full_M, pair.full_N
    kN, kM = C.shape
    sN, sM = np.sqrt(target.area), np.sqrt(source.area)
    smooth, source_tree, neighbourhoods = smooth_setup.result()
    if smooth_candidates:
        from scipy.spatial import cKDTree

        from .threads import thread_budget_size

        workers = thread_budget_size()
        c = neighbourhoods.shape[1]
    for extra_step in range(1, smooth_steps + 1):
        Ys = smooth(source.vertices[dense])
        w = float(smooth_weight) * np.sqrt(kN) / sN  # spectral rows have norm ~ sqrt(k / area)
        extra = (w * Ys / sM, w * source.vertices / sM)
        candidates = None
        if smooth_candidates:
            # Local search: the best matches of the weighted joint embedding lie near the smoothed
            # image in space, so a target vertex's candidates are the neighbourhood of the source
            # vertex nearest to its smoothed image. The reverse search (source vertices no target
            # vertex reached) looks among the target vertices whose smoothed images are nearest.
            nearest = source_tree.query(Ys, 1, workers=workers)[1]
            image_tree = cKDTree(Ys)
            candidates = (neighbourhoods[nearest],
                          lambda need, tree=image_tree: tree.query(source.vertices[need], c)[1].reshape(-1, c))
        # The main solver (Sinkhorn by default) even after a nearest-neighbour dense recovery: the
        # smoothing gains rely on the plan's balance (measured: with nearest neighbour it loses).
        dense = pointwise(C, Crev, dense=True, extra=extra, candidates=candidates, use=solver)
        C = filtered(p2p_to_fmap(dense, full_M[:, :kM], full_N[:, :kN], target.mass), ("both", "fmap"))
        fN, fM = frames(kN, kM)
        e = wavelet_energy(C, dense, wp.pinv_full("M", kM), wp.pinv_full("N", kN), fM, fN, wp.gram("M", kM, True))
        final = extra_step == smooth_steps
        yield RefineState(step + extra_step, int(max(C.shape)), C, e, time.perf_counter() - t0, final,
                          {"k_N": kN, "k_M": kM, "method": method, "smooth_step": extra_step,
                           "total_steps": total_steps}, _p2p=dense)
        t0 = time.perf_counter()


def _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol, sinkhorn_reverse):
    return PointwiseSolver(pointwise, direction, int(sinkhorn_knn), float(sinkhorn_eps), int(sinkhorn_iters),
                           float(sinkhorn_tol), sinkhorn_reverse)


def ifm_refiner(
    source, target, init: InitialMap, k_step: int = 5, k_max: int = 100, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "both", lmax: str = "current", pointwise: str = "sinkhorn",
    sinkhorn_knn: int = 10, sinkhorn_eps: float = 0.01, sinkhorn_iters: int = 20, sinkhorn_tol: float = 0.0,
    sinkhorn_reverse: str = "uncovered", marginals: str = "area", samples: int | None = None, seed: int = 0,
    final_pointwise: str = "auto", topological_noise: bool = False, k_limit_M: int | None = None,
    bijective: bool = False, smooth_steps: int = 2, smooth_weight: float = 30.0, smooth_time: float = 2.0,
    filter_until: int | None = None, smooth_candidates: int = 32, smooth_scale: str = "finer",
) -> Iterator[RefineState]:
    """IFM (Algorithm 1 of Liu et al. 2022) as a step iterator of :class:`~corrkit.maps.RefineState`.

    From the initial ``k0 x k0`` map, for ``k = k0, k0 + k_step, ..., k_max``: pointwise map by the
    fast Sinkhorn filter (``direction``: ``"pushforward"`` = Eq. 11, ``"adjoint"`` = ZoomOut's
    form), then ``C_k`` by Eq. (13). Step 0 is the initial map (its pointwise map by the same
    rule); each later state carries ``k``, ``C_k``, the pointwise map recovered from ``C_k`` (the
    next iteration's input; on the last step, line 9 of Algorithm 1) and the energy of Eq. (6) of
    that pair on the working vertices. ``samples``: the accelerated variant on Euclidean
    farthest-point samples (seeded by ``seed``), the dense map recovered once at the end
    (``final_pointwise="same"`` by the same solver on all vertices, ``"nn"`` by nearest
    neighbour, ``"auto"``: nearest neighbour when smooth steps follow, else the same solver).
    ``topological_noise``: ``k_M`` and ``k_N`` follow :func:`topological_schedule` (section 5.3),
    searching ``k_M`` among ``k_limit_M`` source eigenvalues (default ``1.5 k_max``).
    ``marginals``: Sinkhorn marginals from vertex areas or uniform (always uniform on samples).
    ``bijective``, ``smooth_steps``, ``smooth_weight``, ``smooth_time``, ``smooth_candidates``,
    ``smooth_scale`` and ``filter_until``: the extensions described in :func:`_wavelet_iterations`. By default two
    Dirichlet-aware steps follow Algorithm 1 (chosen on FAUST_r training pairs: 0.75x ZoomOut's
    error against 0.81x without them, and IFM* 0.84x against 0.91x; a third step gains 0.5 % and
    2 % and costs a quarter more time); ``smooth_steps=0`` is the paper's method alone.
    """
    solver = _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol,
                     sinkhorn_reverse)
    n_min = min(source.n_vertices, target.n_vertices)
    k_max = min(int(k_max), n_min)  # a mesh has only n eigenfunctions (small meshes: k_max > n)
    k0 = min(int(min(init.C.shape)), k_max)
    kM_all = None
    if topological_noise:
        kM_all = int(k_limit_M or int(np.ceil(1.5 * k_max)))
        ev_M, _ = source.eigenbasis(kM_all)
        ev_N, _ = target.eigenbasis(k_max)
        schedule = topological_schedule(ev_M, ev_N, k0, k_max, int(k_step))
        kM_all = len(ev_M)
    else:
        schedule = ifm_schedule(k0, int(k_step), k_max)
    yield from _wavelet_iterations(
        source, target, init, schedule, n_scales, filter, lmax, solver, samples, seed, marginals,
        final_pointwise, kM_all=kM_all, method="ifm", bijective=bool(bijective), smooth_steps=int(smooth_steps),
        smooth_weight=float(smooth_weight), smooth_time=float(smooth_time),
        smooth_candidates=int(smooth_candidates or 0), smooth_scale=str(smooth_scale),
        filter_until=None if filter_until is None else int(filter_until),
    )


def mwp_refiner(
    source, target, init: InitialMap, k: int | None = None, iterations: int = 10, n_scales: int = 7,
    direction: str = "adjoint", filter: str = "fmap", pointwise: str = "nn", sinkhorn_knn: int = 10,
    sinkhorn_eps: float = 0.1, sinkhorn_iters: int = 20, sinkhorn_tol: float = 0.0,
    sinkhorn_reverse: str = "uncovered", marginals: str = "area", samples: int | None = None, seed: int = 0,
) -> Iterator[RefineState]:
    """MWP (Hu et al. 2021): the filtered update of Eq. (13) iterated at a fixed size ``k``.

    ``k`` defaults to the initial map's size (a larger ``k`` zero-pads it). Stops after
    ``iterations`` or when the pointwise map no longer changes. The pointwise step is nearest
    neighbour by default (``pointwise="sinkhorn"`` for the fast Sinkhorn filter).
    """
    solver = _solver(direction, pointwise, sinkhorn_knn, sinkhorn_eps, sinkhorn_iters, sinkhorn_tol,
                     sinkhorn_reverse)
    k = min(int(k or min(init.C.shape)), source.n_vertices, target.n_vertices)
    schedule = [(k, k)] * int(iterations)
    yield from _wavelet_iterations(
        source, target, init, schedule, n_scales, filter, "current", solver, samples, seed, marginals,
        "same", stop_when_fixed=True, method="mwp",
    )
