"""Partial functional maps (Rodolà et al., CGF 2017): the initial map of a part against a full shape.

With ``P`` the part and ``F`` the full shape, ``C_PF`` (``k_F x k_P``, ``k_F = ceil(k_P / r)`` for the
area ratio ``r``) carries coefficients on ``P`` to coefficients on ``F``, and the part indicator
``eta`` on ``F`` is optimised jointly by alternating two steps (in the full shape's unit area):

- **C-step**: minimise ``sum_p w_p ||C a_p - b_p(eta)||^2 + w_lap ||C Lambda_P - Lambda_F C||^2 +
  w_slant ||S . C||^2`` with ``a_p = Phi_P^+ f_p`` the part's descriptors, ``b_p(eta) = Phi_F^+
  (eta f'_p)`` the full shape's descriptors restricted to the part (and rescaled to the part's
  norm), ``S`` the slanted-diagonal penalty (:func:`corrkit.partial.slanted_mask`) and ``w_p`` the
  iteratively reweighted least-squares weights of PFM's robust l2,1 data term. Row-separable: one
  ``k_P x k_P`` solve per row.
- **eta-step**: the map carries the part's indicator function ``1_P`` to ``Phi_F C Phi_P^+ 1_P`` on
  ``F``; ``eta`` keeps the region where it is largest, of area ``r area(F)`` (heat-smoothed, see
  :class:`corrkit.partial.PartIndicator`).

In corrkit's convention the returned ``C`` is ``(k_N, k_M)``: ``C_PF`` for a partial source,
``C_PF^T`` (the map from the full source to the part) for a partial target.
"""

from __future__ import annotations

import time

import numpy as np

from .maps import InitialMap, fmap_to_p2p
from .partial import Partiality, PartIndicator, common_scale, mark_unmatched, pairwise_distances, slanted_mask


def _fit_rows(a: np.ndarray, b: np.ndarray, col_w: np.ndarray, penalty: np.ndarray) -> np.ndarray:
    """``C`` (rows of ``b``) minimising ``sum_p col_w[p] ||C a_p - b_p||^2 + sum_ij penalty_ij C_ij^2``."""
    aw = a * col_w[None, :]
    gram = aw @ a.T  # (k_P, k_P)
    rhs = b @ aw.T  # (k_F, k_P)
    C = np.empty((b.shape[0], a.shape[0]))
    ridge = 1e-10 * max(np.trace(gram) / len(gram), 1e-12)
    for i in range(b.shape[0]):
        C[i] = np.linalg.solve(gram + np.diag(penalty[i] + ridge), rhs[i])
    return C


def common_wks(M, N, lm_M, lm_N, partiality: Partiality, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """WKS (and landmark WKS) of a partial pair on *one* energy grid, columns unit-normalised.

    The default WKS spreads its energies over each shape's own spectrum, but a part's spectrum is
    that of a smaller shape: its ``k``-th eigenvalue is near the full shape's ``k / r``-th. Here
    both shapes (in one scale, :class:`corrkit.partial.CommonScale`) use the log-energies between
    the full shape's ``lambda_2`` and the part's ``lambda_k`` (``k = descriptor_k``), the full shape
    with ``ceil(k / r)`` eigenpairs so that it covers them too.
    """
    from .descriptors import landmark_wks, normalize_columns, wks

    k = int(values.get("descriptor_k", 100))
    n_desc, sub = int(values.get("n_descriptors", 100)), int(values.get("subsample", 5))
    n_lm = int(values.get("landmark_energies", 16))
    part, full = partiality.split(M, N)
    ev_P, phi_P = part.eigenbasis(min(k, part.n_vertices))
    ev_F, phi_F = full.eigenbasis(partiality.full_size(k, full.n_vertices))
    bounds = (float(np.log(max(ev_F[1], 1e-300))), float(np.log(max(ev_P[-1], 1e-300))))
    out = []
    for shape, (ev, phi) in ((M, (ev_P, phi_P) if part is M else (ev_F, phi_F)),
                             (N, (ev_P, phi_P) if part is N else (ev_F, phi_F))):
        lm = lm_M if shape is M else lm_N
        parts = [wks(ev, phi, n_desc, bounds=bounds)[:, ::sub]]
        if lm is not None and len(lm):
            parts.append(landmark_wks(ev, phi, lm, n_lm, bounds=bounds))
        out.append(normalize_columns(np.hstack(parts), shape.mass))
    return out[0], out[1]


def partial_fit(part, full, desc_P: np.ndarray, desc_F: np.ndarray, partiality: Partiality, k: int,
                w_lap: float = 1e-2, w_slant: float = 1.0, iterations: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """``(C_PF (k_F, k_P), eta (n_F,) bool)`` by the alternation of the module docstring.

    ``part``/``full`` are shapes in one scale (:class:`corrkit.partial.CommonScale`); ``desc_*``
    their descriptors (same columns, unit-normalised on each shape).
    """
    k_P = min(int(k), part.n_vertices)
    k_F = partiality.full_size(k_P, full.n_vertices)
    ev_P, phi_P = part.eigenbasis(k_P)
    ev_F, phi_F = full.eigenbasis(k_F)
    mass_P, mass_F = part.mass, full.mass
    a = phi_P.T @ (mass_P[:, None] * desc_P)
    norms_P = np.sqrt((mass_P[:, None] * desc_P**2).sum(axis=0))
    scale = max(float(ev_F[-1]), 1e-12)
    lap = (ev_F[:, None] - ev_P[None, :]) ** 2 / scale**2
    penalty = w_lap * lap + w_slant * slanted_mask(k_F, k_P, k_F / k_P)
    indicator = PartIndicator(full, partiality.ratio)
    eta = indicator.mask
    one_P = phi_P.T @ mass_P  # coefficients of the part's indicator function
    col_w = np.ones(desc_P.shape[1])
    C = np.zeros((k_F, k_P))
    for _ in range(max(1, int(iterations))):
        masked = desc_F * eta[:, None]
        norms = np.sqrt((mass_F[:, None] * masked**2).sum(axis=0))
        masked *= (norms_P / np.maximum(norms, 1e-300))[None, :]
        b = phi_F.T @ (mass_F[:, None] * masked)
        for _irls in range(3):
            C = _fit_rows(a, b, col_w, penalty)
            residual = np.linalg.norm(C @ a - b, axis=0)
            col_w = 1.0 / np.maximum(residual, 1e-3 * max(float(residual.mean()), 1e-300))
        carried = phi_F @ (C @ one_P)  # the part's indicator carried to the full shape
        eta = indicator.update(np.maximum(carried, 0.0) * mass_F)
    return C, eta


#: The landmark-geodesic start needs at least this many landmarks left on the part.
GEODESIC_MIN_LANDMARKS = 2
#: The ratio read off the start is raised by this fraction: an indicator too large costs the
#: refinement less than one too small (FAUST_r training cuts, ratio off by -12 % / +12 %: IFM error
#: 0.033 / 0.020 against 0.014 at the true ratio), and the reading is off by 0.08 on average.
RATIO_MARGIN = 0.08  # chosen on 5 training cuts: mean IFM error 0.035 (margin 0), 0.026 (0.08), 0.028 (0.15)
#: Weight of the side terms (:func:`_side_terms`) against the distances, in median landmark distances.
SIDE_WEIGHT = 0.1  # chosen on 20 FAUST_r training cuts (start error 0.075 -> 0.049; 0.05-0.15 alike)
#: Anchors grown from the landmarks by the start (:func:`grown_anchors`; 0: the landmarks alone).
ANCHOR_ROUNDS = 16  # FAUST_r training cuts, after IFM: 2 landmarks 0.041 -> 0.038 (14 cuts), 3: 0.035 -> 0.032 (12)
#: A match is cycle consistent within this many mean edge lengths of the part (1 and 4: alike).
ANCHOR_CYCLE = 2.0
#: A branched growth's second mode lies at least this far (geodesic, sqrt(area) of the full shape)
#: from the first (:func:`grown_anchors`; a foot's mirror image is about 0.6 away, a hand's 0.9).
SECOND_MODE = 0.2


class SideTerms:
    """The side terms of one shape's distance functions (:func:`_side_terms`), each gradient computed once.

    Distances to landmarks fix a point only up to a mirror image (two landmarks: its reflection
    across the geodesic between them). For a pair ``(a, b)`` of distance functions, the sine of the
    angle from ``grad X_a`` to ``grad X_b`` about the outward normal says on which side a point is.
    """

    def __init__(self, shape):
        from .geometry import face_normals, gradient_operator

        V, self.faces = shape.vertices, shape.faces
        self.G, self.area = gradient_operator(V, self.faces)
        self.normal = face_normals(V, self.faces)
        self.n = len(V)
        self.weight = np.bincount(self.faces.ravel(), weights=np.repeat(self.area, 3), minlength=self.n)
        self.grads: list[np.ndarray] = []
        self._sines: dict[tuple[int, int], np.ndarray] = {}

    def sines(self, X: np.ndarray, pairs: list[tuple[int, int]]) -> np.ndarray:
        """``(n, len(pairs))`` per-vertex sines for the column pairs of ``X`` (columns are appended
        only: a column's gradient is reused, so a rescaled ``X`` must keep its columns' order)."""
        while len(self.grads) < X.shape[1]:
            self.grads.append(np.asarray(self.G @ X[:, len(self.grads)]).reshape(-1, 3))
        out = []
        for a, b in pairs:
            if (a, b) not in self._sines:
                ga, gb = self.grads[a], self.grads[b]
                sine = np.einsum("ij,ij->i", np.cross(ga, gb), self.normal)
                sine /= np.maximum(np.linalg.norm(ga, axis=1) * np.linalg.norm(gb, axis=1), 1e-300)
                per_vertex = np.bincount(self.faces.ravel(), weights=np.repeat(sine * self.area, 3), minlength=self.n)
                self._sines[(a, b)] = per_vertex / np.maximum(self.weight, 1e-300)
            out.append(self._sines[(a, b)])
        return np.stack(out, axis=1) if out else np.zeros((self.n, 0))


def _side_terms(shape, X: np.ndarray) -> np.ndarray:
    """``(n, l (l - 1) / 2)``: the side terms (:class:`SideTerms`) of every pair of columns of ``X``."""
    pairs = [(a, b) for a in range(X.shape[1]) for b in range(a + 1, X.shape[1])]
    return SideTerms(shape).sines(X, pairs)


def geodesic_coordinates(part, full, lm_part: np.ndarray, lm_full: np.ndarray,
                         side_weight: float = SIDE_WEIGHT) -> tuple[np.ndarray, np.ndarray]:
    """``(X_part (n_P, d), X_full (n_F, d))``: each vertex's geodesic distances to the landmarks.

    Heat-method geodesics (:mod:`corrkit.evaluation`). The part's distances are rescaled by the
    median ratio of the landmarks' pairwise distances on the two shapes, so that two bodies of
    different sizes compare (one landmark pair: their one ratio). On meshes, ``side_weight`` times
    the median landmark distance times :func:`_side_terms` is appended (which side of each
    landmark pair a point lies on: distances alone cannot tell a point from its mirror image).
    """
    from .geodesics import geodesic_solver

    X_P = geodesic_solver(part, for_matching=True).distances(lm_part).T
    X_F = geodesic_solver(full, for_matching=True).distances(lm_full).T
    return landmark_coordinates(part, full, X_P, X_F, lm_part, lm_full, side_weight)


def finite_distances(R: np.ndarray) -> np.ndarray:
    """``R (n, l)`` with each column's ``inf`` (no path: another connected component of the matching
    Laplacian) replaced by that column's largest finite distance (0 when it has none).

    On a point cloud the agreement weights of the matching Laplacian cut a few points off (FAUST_r
    021's vertex cloud: 6 of 5,000); their ``inf`` made the landmark coordinates NaN, every part vertex
    then matched full vertex 0, and a partial mesh against such a cloud failed with "the initial
    functional map has rank 1".
    """
    R = np.asarray(R, dtype=np.float64)
    bad = ~np.isfinite(R)
    if not bad.any():
        return R
    cap = np.where(bad, -np.inf, R).max(axis=0)
    cap = np.where(np.isfinite(cap), cap, 0.0)
    return np.where(bad, cap[None, :], R)


def landmark_coordinates(part, full, X_P: np.ndarray, X_F: np.ndarray, lm_part: np.ndarray, lm_full: np.ndarray,
                         side_weight: float = SIDE_WEIGHT, sides: tuple | None = None,
                         pairs: list[tuple[int, int]] | None = None,
                         mirror: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """:func:`geodesic_coordinates` from the distances ``X_P (n_P, l)``/``X_F (n_F, l)`` to the landmarks.

    ``sides``: the two shapes' :class:`SideTerms` (reused across calls); ``pairs``: the column pairs
    that get side terms (default: all); ``mirror``: the part's side terms change sign, so that its
    points match the mirror images of theirs (a hypothesis of :mod:`corrkit.partial_select`).
    """
    lm_part, lm_full = np.asarray(lm_part), np.asarray(lm_full)
    X_P, X_F = finite_distances(X_P), finite_distances(X_F)
    d_P, d_F = pairwise_distances(X_P[lm_part]), pairwise_distances(X_F[lm_full])
    ok = d_P > 1e-12
    scale = float(np.median(d_F[ok] / d_P[ok])) if ok.any() else 1.0
    X_P = X_P * scale
    meshes = not (part.is_point_cloud or full.is_point_cloud)
    if side_weight > 0 and meshes and ok.any():
        w = float(side_weight) * float(np.median(d_F[ok]))
        if pairs is None:
            pairs = [(a, b) for a in range(X_P.shape[1]) for b in range(a + 1, X_P.shape[1])]
        side_P, side_F = sides if sides is not None else (SideTerms(part), SideTerms(full))
        X_P = np.hstack([X_P, (-w if mirror else w) * side_P.sines(X_P, pairs)])
        X_F = np.hstack([X_F, w * side_F.sines(X_F, pairs)])
    return X_P, X_F


def grown_anchors(part, full, lm_part: np.ndarray, lm_full: np.ndarray, rounds: int = ANCHOR_ROUNDS,
                  cycle: float = ANCHOR_CYCLE, side_weight: float = SIDE_WEIGHT,
                  mirror: bool = False, branch: int | None = None) -> tuple[np.ndarray, ...]:
    """``(X_part, X_full, anchors on the part, anchors on the full shape)`` by growing the landmarks.

    Each round matches by :func:`landmark_coordinates` of the current anchors, then adds one anchor:
    the part vertex farthest (geodesically) from the anchors among those with a path to one (not a
    point cut off from the rest of a cloud) and whose match is cycle consistent (the full vertex's
    nearest part vertex in the same coordinates lies within ``cycle`` mean edge lengths of it), with
    its match. Far from two landmarks their distance gradients are
    nearly parallel, so neither distances nor side terms place a point there; an anchor there does.
    Side terms pair each anchor with the given landmarks only (every pair of anchors: about as
    accurate on training cuts, 3-4 times slower). ``X_*`` are the last round's
    :func:`landmark_coordinates`; ``rounds=0`` gives :func:`geodesic_coordinates`; ``mirror`` is
    :func:`landmark_coordinates`' (the mirror-image hypothesis, grown the same way).

    ``branch`` (0-based round): that round's new anchor is matched to its *second mode* instead, the
    full vertex nearest in the coordinates among those farther than :data:`SECOND_MODE` from the
    first match. Two landmarks close together on a body's midline (the top of the head and the chin)
    have nearly the same distances at a point and at its mirror image, so the first far anchor (a
    foot) may land on the wrong side, and every later round builds on it.
    """
    from .geodesics import geodesic_solver
    from .maps import nearest_neighbors

    sol_P, sol_F = geodesic_solver(part, for_matching=True), geodesic_solver(full, for_matching=True)
    meshes = not (part.is_point_cloud or full.is_point_cloud)
    sides = (SideTerms(part), SideTerms(full)) if meshes else None
    given = len(lm_part)
    a_P, a_F = [int(v) for v in lm_part], [int(v) for v in lm_full]
    R_P, R_F = sol_P.distances(a_P).T, sol_F.distances(a_F).T
    edge = float(part.mean_edge_length)
    for r in range(int(rounds) + 1):
        m = len(a_P)
        pairs = [(a, b) for a in range(m) for b in range(a + 1, m) if a < given]
        X_P, X_F = landmark_coordinates(part, full, R_P, R_F, np.array(a_P), np.array(a_F), side_weight,
                                        sides, pairs, mirror)
        land = nearest_neighbors(X_P, X_F)
        if r == int(rounds):
            break
        back = nearest_neighbors(X_F, X_P)
        loop = np.linalg.norm(part.vertices[back[land]] - part.vertices, axis=1)
        nearest = R_P.min(axis=1)  # each part vertex's distance to the anchors: inf with no path to any
        candidates = np.flatnonzero((loop <= cycle * edge) & np.isfinite(nearest))
        if not len(candidates):
            break
        p = int(candidates[np.argmax(nearest[candidates])])
        f = int(land[p])
        if r == branch:
            away = np.flatnonzero(sol_F.distances([f]).ravel() > SECOND_MODE * np.sqrt(float(full.area)))
            if len(away):
                f = int(away[np.argmin(np.linalg.norm(X_F[away] - X_P[p], axis=1))])
        a_P.append(p)
        a_F.append(f)
        R_P = np.hstack([R_P, sol_P.distances([p]).T])
        R_F = np.hstack([R_F, sol_F.distances([f]).T])
    return X_P, X_F, np.array(a_P), np.array(a_F)


#: Which start hypotheses :func:`geodesic_initial_map` scores (:mod:`corrkit.partial_select`).
HYPOTHESES = {"off": (), "mirror": ("anchors", "mirror"), "all": ("anchors", "landmarks", "mirror", "drop"),
              "refined": ("anchors", "mirror", "drop"), "branched": ("anchors", "mirror", "drop", "branch")}
#: The hypothesis sets whose starts are scored after a cheap refinement (:func:`geodesic_initial_map`).
REFINED = ("refined", "branched")
#: FAUST_r training cuts (20 pairs, 2-4 landmarks): IFM error on the kept part, see docs/studies/point_clouds.md;
#: ``branched`` since round 15 (21 flip analogues: 123.0 -> 30.2, docs/studies/plane15.md).
HYPOTHESES_DEFAULT = "branched"


def geodesic_initial_map(source, target, landmarks: np.ndarray, partiality: Partiality, k: int,
                         estimate_ratio: bool = True, anchors: int = ANCHOR_ROUNDS,
                         hypotheses: str = HYPOTHESES_DEFAULT) -> InitialMap:
    """The initial map of a partial pair from its landmarks: match vertices by their distances to them.

    Every vertex of the part is matched to the vertex of the full shape whose geodesic distances to
    the landmarks are nearest (:func:`geodesic_coordinates`): distances from landmarks are
    intrinsic and do not see the cut, where the descriptors of a part (WKS, even landmark WKS)
    change near its new boundary. On FAUST_r training pairs cut to 60-80 % with 2-4 landmarks left,
    this start had a mean error of 0.05-0.10 against 0.4-0.6 for the partial functional map fit.
    A partial target's map is that match; a partial source's target vertices are matched to the
    nearest source vertex in the same coordinates and marked ``-1`` outside the part indicator.
    ``C`` is fitted to the map (:func:`corrkit.partial_refine.init_from_map`). ``anchors`` extra
    anchors are grown from the landmarks first (:func:`grown_anchors`): with two landmarks, the
    distances leave the regions far from both ambiguous.

    ``hypotheses`` (a key of :data:`HYPOTHESES`; ``off``: the grown anchors alone): the start's
    alternatives (:func:`corrkit.partial_select.start_hypotheses`) are scored without ground truth
    (:func:`corrkit.partial_select.choose_start`) and the best one is kept; ``info["hypotheses"]``
    lists their scores and ``info["start"]`` names the one chosen. With ``refined``, each start of a
    partial target is scored after a cheap partial IFM (:func:`corrkit.partial_select.cheaply_refined`)
    and the start whose refinement scores best is kept; a partial source (whose states do not give
    a part-to-full map to score) compares the grown anchors with their mirror image as they are.

    ``estimate_ratio``: the area ratio is read off this map (:func:`corrkit.partial.map_area_ratio`;
    the start does not assume a ratio, so its map is not biased towards one), raised by
    :data:`RATIO_MARGIN`, and replaces ``partiality``'s; ``info["partial"]["measured"]`` keeps the
    measured one.
    """
    from .maps import nearest_neighbors
    from .partial import map_area_ratio
    from .partial_refine import init_from_map

    t0 = time.perf_counter()
    lm = np.asarray(landmarks, dtype=np.int64)
    lm_part, lm_full = (lm[:, 0], lm[:, 1]) if partiality.side == "source" else (lm[:, 1], lm[:, 0])
    part, full = partiality.split(source, target)
    kinds = HYPOTHESES.get(hypotheses)
    if kinds is None:
        from .errors import ParameterError

        raise ParameterError(f"unknown partial_hypotheses {hypotheses!r}",
                             fix=f"Choose one of {', '.join(HYPOTHESES)}.")

    def ratio_of(land: np.ndarray) -> float:
        """The area ratio of a part-to-full map: read off it (raised by the margin) or the given one."""
        if not estimate_ratio:
            return partiality.ratio
        read = map_area_ratio(part, full, np.arange(part.n_vertices), land)
        return float(min(read * (1.0 + RATIO_MARGIN), 1.0))

    table, name, ratio = None, "anchors", None
    if kinds and len(lm_part) >= 2:
        from .partial_select import MapDistortion, choose_start, kept_branch, start_hypotheses

        if hypotheses in REFINED and partiality.side == "source":
            kinds = HYPOTHESES["mirror"]  # no cheap refinement of a partial source: only the mirror's test
        found = start_hypotheses(part, full, lm_part, lm_full, int(anchors), kinds)
        scorer = MapDistortion(part, full, lm_part=lm_part, lm_full=lm_full)
        scored, ratios = found, None
        if hypotheses in REFINED and partiality.side == "target":
            from .partial_select import cheaply_refined

            ratios = [ratio_of(h[1]) for h in found]
            scored = [(h[0], cheaply_refined(source, target, h[1], lm, r, k))  # (checkpoints: cancel)
                      for h, r in zip(found, ratios, strict=True)]
        best, table = choose_start(scored, scorer)
        best = kept_branch(found, table, best, full)
        name, land, grown, X_P, X_F = found[best]
        if ratios is not None:
            ratio = ratios[best]  # read off the chosen start already
    else:
        X_P, X_F, a_P, _ = grown_anchors(part, full, lm_part, lm_full, rounds=int(anchors))
        land = nearest_neighbors(X_P, X_F)  # part vertex -> full vertex
        grown = int(len(a_P) - len(lm))
    measured = partiality.ratio
    if estimate_ratio:
        partiality = Partiality(partiality.side, ratio_of(land) if ratio is None else ratio)
    if partiality.side == "target":
        p2p = land
    else:
        indicator = PartIndicator(full, partiality.ratio)
        eta = indicator.update(np.bincount(land, weights=part.mass, minlength=full.n_vertices))
        p2p = mark_unmatched(nearest_neighbors(X_F, X_P), eta)
    t_map = time.perf_counter() - t0
    init = init_from_map(source, target, p2p, partiality, k, landmarks)
    init.info["partial"]["measured"] = measured
    init.info.update(descriptors=0, start="landmark geodesics" + ("" if name == "anchors" else f" ({name})"),
                     anchors=grown, hypotheses=table,
                     timings={"descriptors": t_map, "fit": time.perf_counter() - t0 - t_map})
    return init


def partial_initial_map(source, target, landmarks, partiality: Partiality, k: int, values: dict,
                        descriptor: str = "wks", w_lap: float = 1e-2, w_slant: float = 1.0,
                        iterations: int = 5, start: str = "auto", estimate_ratio: bool = True,
                        anchors: int = ANCHOR_ROUNDS, hypotheses: str = HYPOTHESES_DEFAULT) -> InitialMap:
    """The :class:`~corrkit.maps.InitialMap` of a partial pair (see the module docstring).

    ``landmarks`` are ``(l, 2)`` cleaned indices ``[source, target]``; ``values`` the descriptor
    plugin's parameters. ``info`` records ``partial`` (side and ratio) and ``indicator`` (the part
    of the full shape, bool over its vertices); a partial source's dense map is ``-1`` outside it.

    ``start``: ``auto`` (:func:`geodesic_initial_map` with at least :data:`GEODESIC_MIN_LANDMARKS`
    landmarks, else the fit above) or ``pfm`` (always the fit); ``estimate_ratio`` (the ratio was
    not given) lets the geodesic start read the area ratio off its map; ``anchors`` is its
    :func:`grown_anchors` rounds and ``hypotheses`` its alternatives (:func:`geodesic_initial_map`).
    """
    from .initial import shape_descriptors

    count = 0 if landmarks is None else len(landmarks)
    if start == "auto" and count >= GEODESIC_MIN_LANDMARKS:
        return geodesic_initial_map(source, target, landmarks, partiality, k, estimate_ratio, anchors, hypotheses)

    t0 = time.perf_counter()
    M, N = common_scale(source, target, partiality)
    lm_M = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 0]
    lm_N = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    if descriptor == "wks":
        desc_M, desc_N = common_wks(M, N, lm_M, lm_N, partiality, values)
    else:
        desc_M = shape_descriptors(source, lm_M, descriptor, values)
        desc_N = shape_descriptors(target, lm_N, descriptor, values)
    t_desc = time.perf_counter() - t0
    if partiality.side == "source":
        C_PF, eta = partial_fit(M, N, desc_M, desc_N, partiality, k, w_lap, w_slant, iterations)
        C = C_PF
    else:
        C_PF, eta = partial_fit(N, M, desc_N, desc_M, partiality, k, w_lap, w_slant, iterations)
        C = C_PF.T.copy()
    kN, kM = C.shape
    phi_M, phi_N = M.eigenbasis(kM)[1], N.eigenbasis(kN)[1]
    marks = eta if partiality.side == "source" else None
    info = {"landmarks": landmarks, "descriptors": desc_M.shape[1], "indicator": eta,
            "partial": {"side": partiality.side, "ratio": partiality.ratio},
            "timings": {"descriptors": t_desc, "fit": time.perf_counter() - t0 - t_desc}}
    return InitialMap(C=C, info=info, dense=lambda: mark_unmatched(fmap_to_p2p(C, phi_M, phi_N, "adjoint"), marks))
