"""Choosing among partial maps without ground truth: the geodesic distortion of a part-to-full map.

A map between a part ``P`` and a full shape ``F`` of near-isometric bodies should keep geodesic
distances up to one scale ``s`` (the bodies' sizes differ). :class:`MapDistortion` measures how far it
is from that: for ``S`` farthest-point samples ``a`` of the part and every part vertex ``v``,

``distortion = mean |d_F(f(a), f(v)) - s d_P(a, v)| / mean(s d_P(a, v))``

with ``s`` the median of ``d_F / d_P`` over the pairs not too close (the map's error dominates their
ratio). It needs no ground truth and sees what the landmarks' distances cannot: a map that is the
mirror image of the right one about the geodesic between two landmarks keeps every distance to
the landmarks but not the distances between other points (a body is not symmetric about that
line). Geodesics on a cut part can be longer than on the full shape (paths around the cut), which
adds the same offset to every hypothesis of one pair.

:func:`start_hypotheses` gives the landmark start's alternatives (:func:`corrkit.partial_init.grown_anchors`):
the grown anchors, the landmarks alone, the mirror image, and each landmark left out in turn.
"""

from __future__ import annotations

import numpy as np

#: Part samples of the distortion (each a heat-method solve on both shapes).
DISTORTION_SAMPLES = 48


class MapDistortion:
    """The geodesic distortion (module docstring) of maps from one part onto one full shape.

    The part's distances are computed once; each call solves ``samples`` distances on the full shape.
    With landmarks ``lm_part``/``lm_full`` (two or more, meshes), :meth:`orientation` measures the
    side agreement.
    """

    def __init__(self, part, full, samples: int = DISTORTION_SAMPLES, seed: int = 0,
                 lm_part: np.ndarray | None = None, lm_full: np.ndarray | None = None):
        from .geodesics import geodesic_solver
        from .geometry import farthest_point_sampling

        self.samples = farthest_point_sampling(part.vertices, min(int(samples), part.n_vertices), seed)
        sol_P = geodesic_solver(part, for_matching=True)
        self.D_P = sol_P.distances(self.samples)  # (S, n_P)
        self._full = geodesic_solver(full, for_matching=True)
        finite = np.isfinite(self.D_P)
        self._far = finite & (self.D_P > 0.1 * float(self.D_P[finite].max()))
        self.mass = np.asarray(part.mass, dtype=np.float64)
        self.sines = None
        meshes = not (part.is_point_cloud or full.is_point_cloud)
        if lm_part is not None and len(lm_part) >= 2 and meshes:
            from .partial_init import SideTerms

            R_P, R_F = sol_P.distances(np.asarray(lm_part)).T, self._full.distances(np.asarray(lm_full)).T
            pairs = [(a, b) for a in range(len(lm_part)) for b in range(a + 1, len(lm_part))]
            self.sines = SideTerms(part).sines(R_P, pairs), SideTerms(full).sines(R_F, pairs)

    def orientation(self, land: np.ndarray) -> float:
        """Side agreement of ``land`` in [-1, 1]: the mass-weighted correlation of each part vertex's
        side terms (:class:`corrkit.partial_init.SideTerms` of the landmark pairs) with its match's.
        Near 1 for a map that keeps the sides, negative for a mirror image; 0 without landmarks."""
        if self.sines is None:
            return 0.0
        s_P, s_F = self.sines
        s_F = s_F[np.asarray(land, dtype=np.int64)]
        num = float((self.mass[:, None] * s_P * s_F).sum())
        den = np.sqrt(float((self.mass[:, None] * s_P**2).sum()) * float((self.mass[:, None] * s_F**2).sum()))
        return num / max(den, 1e-300)

    def __call__(self, land: np.ndarray) -> float:
        """Distortion of ``land (n_P,)``, the full-shape vertex of every part vertex (all >= 0)."""
        land = np.asarray(land, dtype=np.int64)
        D_F = self._full.distances(land[self.samples])[:, land]
        ok = self._far & np.isfinite(D_F)
        if not ok.any():
            return float("inf")
        s = float(np.median(D_F[ok] / self.D_P[ok]))
        both = np.isfinite(D_F) & np.isfinite(self.D_P)
        scaled = s * self.D_P[both]
        return float(np.abs(D_F[both] - scaled).mean() / max(float(scaled.mean()), 1e-300))


#: The ``branch`` hypotheses of :func:`start_hypotheses`: the growth branched at each of these rounds.
BRANCH_ROUNDS = (0, 1, 2)


def start_hypotheses(part, full, lm_part: np.ndarray, lm_full: np.ndarray, rounds: int,
                     kinds: tuple[str, ...] = ("anchors", "landmarks", "mirror", "drop")) -> list[tuple]:
    """``[(name, land (n_P,), anchors grown, X_part, X_full)]``: the landmark start's alternatives.

    ``land`` is each a part-to-full vertex map, by nearest neighbours in the coordinates ``X_*``
    (:func:`~corrkit.partial_init.grown_anchors`).

    ``anchors``: :func:`~corrkit.partial_init.grown_anchors` with ``rounds``; ``landmarks``: the
    landmarks alone (``rounds=0``); ``mirror``: the grown anchors of the mirror image; ``drop``:
    with three or more landmarks, the grown anchors with each landmark left out in turn (``drop<i>``);
    ``branch``: with exactly two landmarks, the growth branched at each round of :data:`BRANCH_ROUNDS`
    (``branch<r>``, :func:`~corrkit.partial_init.grown_anchors`' ``branch``).
    """
    from .maps import nearest_neighbors
    from .partial_init import grown_anchors

    lm_part, lm_full = np.asarray(lm_part), np.asarray(lm_full)
    out = []

    def add(name, keep, r, mirror=False, branch=None):
        X_P, X_F, a_P, _ = grown_anchors(part, full, lm_part[keep], lm_full[keep], rounds=r, mirror=mirror,
                                         branch=branch)
        out.append((name, nearest_neighbors(X_P, X_F), int(len(a_P) - len(keep)), X_P, X_F))

    every = np.arange(len(lm_part))
    if "anchors" in kinds:
        add("anchors", every, int(rounds))
    if "landmarks" in kinds and int(rounds) > 0:
        add("landmarks", every, 0)
    if "mirror" in kinds:
        add("mirror", every, int(rounds), mirror=True)
    if "drop" in kinds and len(lm_part) >= 3:
        for i in range(len(lm_part)):
            add(f"drop{i}", every[every != i], int(rounds))
    if "branch" in kinds and len(lm_part) == 2:
        for b in BRANCH_ROUNDS:
            if b < int(rounds):
                add(f"branch{b}", every, int(rounds), branch=b)
    return out


#: Weight of the side disagreement ``1 - orientation`` against the distortion in :func:`map_score`.
ORIENTATION_WEIGHT = 0.02  # 15 FAUST_r training cuts: 0.02-0.2 alike (IFM 27.3-27.6e-3), 0 picks mirror images


def map_score(scorer: MapDistortion, land: np.ndarray,
              weight: float = ORIENTATION_WEIGHT) -> tuple[float, float, float]:
    """``(score, distortion, orientation)`` of a part-to-full map; lower scores are better.

    ``score = distortion + weight (1 - orientation)``: the distortion cannot tell a map from its
    intrinsic mirror image (a left-right flip of a body keeps every geodesic), the orientation can.
    """
    dist, orient = scorer(land), scorer.orientation(land)
    return dist + float(weight) * (1.0 - orient), dist, orient


def choose_start(hypotheses: list[tuple], scorer: MapDistortion,
                 weight: float = ORIENTATION_WEIGHT) -> tuple[int, list[dict]]:
    """``(index of the best hypothesis, [{name, score, distortion, orientation}] per hypothesis)``.

    ``hypotheses`` are ``(name, land, ...)`` (:func:`start_hypotheses`).
    """
    table = []
    for name, land, *_ in hypotheses:
        score, dist, orient = map_score(scorer, land, weight)
        table.append({"name": name, "score": score, "distortion": dist, "orientation": orient})
    return int(np.argmin([row["score"] for row in table])), table


#: A branched start (``branch<r>``) is kept only when it moves the part's matches by more than this
#: on average (Euclidean, sqrt(area) of the full shape) from the best other start: a different
#: basin. The score alone cannot separate nearby maps: on 15 FAUST_r training cuts where a branch
#: scored best but lay 0.018-0.041 from the plain start, it changed the result by -43.6 to +11.4.
#: On 109 training plane cuts with two landmarks (pose-6/7 targets: a seed-87 plane, seeds 0-7) and
#: the 4 two-landmark training hole cuts, the 14 branches that fixed a failed start lay 0.085-0.128
#: from it, and the three that made a start worse (fresh seeds 4-7: 52 -> 122, 42 -> 112, 46 -> 77)
#: 0.066-0.076. 0.08 keeps every fix and no loss; the gap is thin (0.076 against 0.085). 0.06,
#: chosen before seeds 4-7 were run, kept the three losses (docs/studies/plane15.md).
BRANCH_DISTINCT = 0.08


def kept_branch(hypotheses: list[tuple], table: list[dict], best: int, full,
                distinct: float = BRANCH_DISTINCT) -> int:
    """``best`` (an index of :func:`choose_start`), or the best plain hypothesis when ``best`` is a
    branch whose map lies within ``distinct`` of that one's; ``table`` rows get ``moved``."""
    if not table[best]["name"].startswith("branch"):
        return best
    plain = [i for i, row in enumerate(table) if not row["name"].startswith("branch")]
    if not plain:
        return best
    other = min(plain, key=lambda i: table[i]["score"])
    a, b = np.asarray(hypotheses[best][1]), np.asarray(hypotheses[other][1])
    moved = float(np.linalg.norm(full.vertices[a] - full.vertices[b], axis=1).mean() / np.sqrt(float(full.area)))
    table[best]["moved"] = moved
    return best if moved > float(distinct) else other


#: The cheap refinement of every start hypothesis before it is scored: partial-aware IFM on samples,
#: fewer functions, no smooth steps (1.5-4 s a hypothesis on FAUST_r cuts; its error and score
#: track those of the full IFM run from the same start).
CHEAP_IFM = {"samples": 1000, "k_max": 60, "smooth_steps": 0, "partial_keep_start": False,
             "partial_boundary": False}


def cheaply_refined(source, target, land: np.ndarray, landmarks: np.ndarray, ratio: float, k: int) -> np.ndarray:
    """A partial target's start ``land`` (target vertex -> source vertex) after :data:`CHEAP_IFM`.

    ``ratio`` is the area ratio the refinement uses; ``landmarks`` ``(l, 2)`` ``[source, target]``.
    """
    from .cancel import checkpoint
    from .ifm import ifm_refiner
    from .partial import Partiality
    from .partial_refine import init_from_map

    checkpoint("partial target: refining the start hypotheses")  # each is seconds: a Cancel stops between them
    init = init_from_map(source, target, land, Partiality("target", float(ratio)), int(k), landmarks)
    states = ifm_refiner(source, target, init, partial="target", partial_ratio=float(ratio), **CHEAP_IFM)
    last = None
    for state in states:  # only the final state counts
        checkpoint()
        last = state
    return np.asarray(last.p2p, dtype=np.int64)
