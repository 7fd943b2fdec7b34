"""Confidence of a map without ground truth: a score in [0, 1] per target vertex (1 = reliable).

Conventions (:mod:`corrkit.maps`): M = source, N = target, ``p2p[j]`` the source vertex of target
vertex j, ``C (k_N, k_M) = Phi_N^+ Pi Phi_M``. All lengths are in units of sqrt(area) of the shape
they are measured on, so every score is invariant to scaling either mesh.

The signals (:func:`confidence_features`; each defined, with its formula, in
:mod:`corrkit.confidence_signals`) are non-negative numbers per target vertex that grow where the
map is wrong: ``distortion`` (geodesic distances to anchors), ``residual`` (the functional map's
prediction of the match), ``commute`` (commute-time distances to the anchors), ``fold`` (flipped
one-ring images), ``hires`` (roughness beyond the low-frequency basis), ``stretch`` (edge
stretch), ``cycle`` (forward/backward disagreement), ``entropy`` and ``spread`` (ambiguity of a
Sinkhorn coupling), ``descriptor`` (WKS mismatch) and ``instability`` (movement over the last
steps).

:func:`map_confidence` smooths them over the target (heat diffusion, so a region's signal reaches
all of it) and combines them by a logistic model, ``P(error <= 0.05 sqrt(area))``, whose
coefficients were fitted on FAUST_r training pairs (shapes 0-79) in the automatic setting
(``benchmarks/confidence_study.py``, ``benchmarks/confidence_signals_study.py``,
``benchmarks/confidence_trust_study.py``, ``benchmarks/confidence_ensemble_study.py``;
``benchmarks/confidence_fold_study.py``, ``benchmarks/confidence_flex_fit.py``; docs/studies/correction.md,
docs/studies/conf10.md). The model uses ``distortion``, ``residual``, ``commute`` and ``fold``; the
other signals (``hires`` too) stay for studies.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .cancel import checkpoint

# the signals and their constants, importable from here as before the split
from .confidence_signals import (  # noqa: F401
    COMMUTE_K,
    COMMUTE_OFFSET,
    DISTORTION_OFFSET,
    HIRES_SOURCE_K,
    HIRES_TARGET_K,
    TRUST_FACTOR,
    TRUST_MIN,
    _row_distances,
    _trusted_max,
    backward_map,
    commute_embedding,
    commute_signal,
    coupling_signals,
    cycle_signal,
    descriptor_signal,
    distortion_signal,
    fold_signal,
    hires_signal,
    instability_signal,
    orientation_sign,
    residual_signal,
    stretch_signal,
)

if TYPE_CHECKING:
    from .shape import Shape

#: Signals of :func:`confidence_features`, in the order of :data:`MODEL`'s coefficients.
FEATURES = ("distortion", "residual", "commute", "fold", "hires", "stretch", "cycle", "entropy", "spread", "descriptor",
            "instability")
#: Anchors of the distortion signal (farthest-point samples of the target). 128 against 64 raised the
#: training Spearman of the model from 0.487 to 0.498 (256: 0.499) at twice the geodesic solves.
ANCHORS = 128
#: Heat-diffusion time of the smoothing, in units of area (t = SMOOTH_TIME * area).
SMOOTH_TIME = 3e-3
#: The fold signal counts in the model only beyond this share of flipped image area, after smoothing
#: (on the training pairs, leave-one-subject-out, 0.4-0.6 scored within 0.005 of each other).
FOLD_THRESHOLD = 0.5
_EPS = 1e-3  # features enter the model as log(EPS + f)


@dataclass(frozen=True)
class ConfidenceModel:
    """Logistic combination ``sigmoid(intercept + sum_i coef_i log(eps + f_i))`` of smoothed signals."""

    intercept: float
    coefficients: dict[str, float]

    def __call__(self, features: dict[str, np.ndarray]) -> np.ndarray:
        z = np.full(len(next(iter(features.values()))), float(self.intercept))
        for name, c in self.coefficients.items():
            if c and name in features:
                z += c * np.log(_EPS + features[name])
        return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))


#: The fitted model (see the module docstring): the ``+ fold beyond 0.5 (smoothed 0.003)`` line of
#: ``benchmarks/confidence_fold_study.py fit`` (the fit of ``benchmarks/confidence_study.py``). On
#: the 24 training pairs (automatic setting, IFM maps), smoothing time 3e-3: Spearman 0.532 pooled
#: over vertices (0.453 per pair), AUROC 0.883; left out by subject 0.502 / 0.446 / 0.838. The model
#: before it (distortion, residual, commute) scored 0.512 / 0.430 / 0.836 (left out by subject
#: 0.488 / 0.425 / 0.785). Stretch, WKS flatness, edge length, ring distortion and density together
#: added 0.01 to the two-signal model; the cycle, coupling and descriptor signals lowered it;
#: disagreement with a second map (IFM*, ZoomOut), the spectral resolution at the match and the cost
#: margin of the pointwise step added at most 0.003 (``benchmarks/confidence_signals_study.py``,
#: ``benchmarks/confidence_ensemble_study.py``, docs/studies/correction.md).
#: A model with ``hires`` and weights from a rank loss (``HIRES_MODEL`` of
#: ``benchmarks/confidence_flex_study.py``) scored 0.523 left out by subject but made 3 suggested
#: clicks worse on 17 of 24 training pairs and a mirrored isometry look reliable (mean 0.99), and the
#: search's confidence stage was chosen with this model (docs/studies/conf10.md).
MODEL = ConfidenceModel(-3.987, {"distortion": -0.932, "residual": -0.735, "commute": -0.866, "fold": -0.520})


def target_anchors(target: Shape, count: int = ANCHORS, landmarks: np.ndarray | None = None) -> np.ndarray:
    """Anchors of :func:`distortion_signal`: ``count`` farthest-point samples of the target and the landmarks."""
    from .refine import sample_vertices

    anchors = sample_vertices(target, min(int(count), target.n_vertices), 7)
    if landmarks is not None and len(landmarks):
        anchors = np.unique(np.concatenate([anchors, np.asarray(landmarks)[:, 1]]))
    return anchors


def confidence_features(source: Shape, target: Shape, p2p: np.ndarray, C: np.ndarray | None = None,
                        landmarks: np.ndarray | None = None, history: Sequence[np.ndarray] = (),
                        which: Sequence[str] = FEATURES) -> dict[str, np.ndarray]:
    """The raw signals ``{name: (n,)}`` of :mod:`corrkit.confidence_signals` (``which`` of :data:`FEATURES`).

    ``C`` is needed by ``residual``, ``cycle``, ``entropy`` and ``spread`` (None: fitted to ``p2p``
    at size 50);
    ``landmarks`` ``(l, 2)`` join the anchors; ``history`` holds earlier dense maps.
    """
    p2p = np.asarray(p2p, dtype=np.int64)
    if p2p.shape != (target.n_vertices,):
        raise ValueError(f"p2p must have one entry per target vertex ({target.n_vertices}), got {p2p.shape}")
    if (p2p < 0).any() or (p2p >= source.n_vertices).any():
        raise ValueError("p2p refers to source vertices that do not exist")
    if C is None and ({"residual", "cycle", "entropy", "spread"} & set(which)):
        from .maps import p2p_to_fmap

        k = min(50, source.n_vertices, target.n_vertices)
        C = p2p_to_fmap(p2p, source.eigenbasis(k)[1], target.eigenbasis(k)[1], target.mass)
    out: dict[str, np.ndarray] = {}
    pinned = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    if {"distortion", "commute"} & set(which):
        anchors = target_anchors(target, ANCHORS, landmarks)
    if "distortion" in which:
        out["distortion"] = distortion_signal(source, target, p2p, anchors, pinned=pinned)
        checkpoint()  # after the geodesic solves, the slow part (cancel; a no-op outside corrkit.cancel.cancellable)
    if "commute" in which:
        out["commute"] = commute_signal(source, target, p2p, anchors, pinned=pinned)
    if "residual" in which:
        out["residual"] = residual_signal(source, target, p2p, C)
    if "fold" in which:
        out["fold"] = fold_signal(source, target, p2p)
    if "hires" in which:
        out["hires"] = hires_signal(source, target, p2p)
    if "stretch" in which:
        out["stretch"] = stretch_signal(source, target, p2p)
    if "cycle" in which:
        out["cycle"] = cycle_signal(source, target, p2p, C)
    if {"entropy", "spread"} & set(which):
        out.update({k: v for k, v in coupling_signals(source, target, C).items() if k in which})
    if "descriptor" in which:
        out["descriptor"] = descriptor_signal(source, target, p2p)
    if "instability" in which:
        out["instability"] = instability_signal(source, p2p, history)
    return out


def smooth_signals(target: Shape, features: dict[str, np.ndarray], time: float = SMOOTH_TIME) -> dict[str, np.ndarray]:
    """Each signal diffused over the target by one implicit heat step of time ``time * area`` (cached LU)."""
    if not features:
        return {}
    names = list(features)
    stacked = _smoother(target, time * target.area / target.mean_edge_length ** 2)(
        np.stack([features[n] for n in names], axis=1))
    return {n: np.maximum(stacked[:, i], 0.0) for i, n in enumerate(names)}


def model_inputs(target: Shape, features: dict[str, np.ndarray], time: float = SMOOTH_TIME) -> dict[str, np.ndarray]:
    """The signals as the model takes them: :func:`smooth_signals`, then ``fold`` beyond :data:`FOLD_THRESHOLD`."""
    out = smooth_signals(target, features, time)
    if "fold" in out:
        out["fold"] = np.maximum(out["fold"] - FOLD_THRESHOLD, 0.0)
    return out


_SMOOTHERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _smoother(target, factor: float):
    """:func:`corrkit.smooth_steps.heat_smoother` of ``target`` at ``factor``, cached per shape object."""
    from .smooth_steps import heat_smoother

    entry = _SMOOTHERS.setdefault(target, {})
    key = round(float(factor), 9)
    if key not in entry:
        entry[key] = heat_smoother(target, factor)
    return entry[key]


def unmatched_stand_ins(target: Shape, p2p: np.ndarray) -> np.ndarray:
    """``(n,)`` target indices: each vertex itself, an unmatched one (``-1`` in ``p2p``, not all) its nearest
    matched target vertex, so that ``p2p[stand_ins]`` is a complete map with the same matches."""
    from scipy.spatial import cKDTree

    unmatched = np.asarray(p2p) < 0
    hit = np.flatnonzero(~unmatched)
    stand_in = np.arange(len(unmatched))
    stand_in[unmatched] = hit[cKDTree(target.vertices[hit]).query(target.vertices[unmatched])[1]]
    return stand_in


def map_confidence(source: Shape, target: Shape, p2p: np.ndarray, C: np.ndarray | None = None,
                   landmarks: np.ndarray | None = None, history: Sequence[np.ndarray] = (),
                   model: ConfidenceModel | None = None) -> np.ndarray:
    """Confidence ``(n,)`` in [0, 1] of every target vertex's match (1 = reliable), without ground truth.

    ``p2p (n,)`` target -> source (cleaned indices), ``C`` its functional map (optional),
    ``landmarks`` ``(l, 2)`` the pinned pairs (their vertices get confidence 1), ``history`` the
    dense maps of the last steps. ``model`` defaults to :data:`MODEL`. See the module docstring.

    A partial map's unmatched target vertices (``-1``) get confidence 0; the signals are computed
    with each of them standing in for its nearest matched target vertex (so neighbourhood signals
    stay defined) and the history's ``-1`` entries filled the same way.
    """
    model = model or MODEL
    names = [n for n, c in model.coefficients.items() if c]
    p2p = np.asarray(p2p, dtype=np.int64)
    unmatched = p2p < 0
    if unmatched.any():
        if unmatched.all():
            return np.zeros(len(p2p))
        stand_in = unmatched_stand_ins(target, p2p)
        p2p = p2p[stand_in]
        history = [np.asarray(h)[stand_in] if np.shape(h) == p2p.shape else h for h in history]
        history = [np.where(np.asarray(h) < 0, p2p, h) for h in history]
    raw = confidence_features(source, target, p2p, C, landmarks, history, which=names)
    conf = model(model_inputs(target, raw))
    if landmarks is not None and len(landmarks):
        conf[np.asarray(landmarks)[:, 1]] = 1.0
    conf[unmatched] = 0.0
    return np.clip(conf, 0.0, 1.0)
