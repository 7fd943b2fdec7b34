"""Training-only study of the distortion signal's anchor trust test (corrkit.confidence.distortion_signal).

For each training pair's stored automatic-setting map (``benchmarks/correction_maps.py train``) and
its stored stretch signal and true errors (``benchmarks/confidence_study.py features train``), the
relative deviations against the 64 anchors are computed once; every variant then keeps the
anchors whose own median deviation against the other anchors is at most ``factor`` times the
anchors' median (or at most ``min``; ``factor`` None: every anchor), aggregates over the kept
anchors (max or a percentile), smooths at time 3e-3 and scores the signal alone and the fitted
distortion + stretch model (Spearman pooled / per pair, AUROC for error > 0.05).

    python benchmarks/confidence_trust_study.py > benchmarks/results/confidence_trust_train.log
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_study import feature_file, fit_model, scores  # noqa: E402
from correction_common import load_pair, pair_set  # noqa: E402
from correction_maps import load as load_maps  # noqa: E402

VARIANTS = [(None, 0, "max"), (2, 0.05, "max"), (1.5, 0.05, "max"), (3, 0.05, "max"), (2, 0.02, "max"),
            (2, 0.1, "max"), (1.0, 0.05, "max"), (1.25, 0.05, "max"), (2, 0.05, 90), (None, 0, 90), (2, 0.05, 75)]


def variant(rel: np.ndarray, anchors: np.ndarray, factor: float | None, tmin: float, agg) -> np.ndarray:
    """The distortion signal ``(n,)`` from the deviations ``rel (a, n)`` under one trust rule and aggregation."""
    own = np.median(rel[:, anchors], axis=0)
    if factor is not None:
        keep = own <= max(factor * np.median(own), tmin)
        if keep.any():
            rel = rel[keep]
    return rel.max(0) if agg == "max" else np.percentile(rel, agg, axis=0)


def main() -> int:
    from corrkit.confidence import _EPS, ANCHORS, DISTORTION_OFFSET, smooth_signals, target_anchors
    from corrkit.constraints import landmark_distances
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    recs = []
    for spec in pair_set("train"):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        maps = load_maps("ifm", "train", name, "auto")
        if maps is None:
            continue
        p = load_pair(spec)
        p2p = maps["p2p"]
        anchors = target_anchors(p.target, ANCHORS)
        dN = landmark_distances(p.target, anchors) / np.sqrt(p.target.area)
        dM = landmark_distances(p.source, p2p[anchors]) / np.sqrt(p.source.area)
        rel = np.abs(dN - dM[:, p2p]) / (DISTORTION_OFFSET + dN)
        with np.load(feature_file("ifm", "train", name, "auto")) as d:
            recs.append((p.target, rel, anchors, d["stretch"], d["verts"], d["err"]))
    print(f"{len(recs)} training maps (auto); scores: Spearman pooled / per pair / AUROC")
    for factor, tmin, agg in VARIANTS:
        X, E, R = [], [], []
        for target, rel, anchors, stretch, verts, err in recs:
            sm = smooth_signals(target, {"distortion": variant(rel, anchors, factor, tmin, agg), "stretch": stretch},
                                3e-3)
            X.append(np.stack([np.log(_EPS + sm["distortion"][verts]), np.log(_EPS + sm["stretch"][verts])], 1))
            E.append(err)
            R.append((sm["distortion"][verts], err))
        alone = scores(R)
        c0, c = fit_model(np.concatenate(X), np.concatenate(E))
        both = scores([(-(c0 + x @ c), e) for x, e in zip(X, E, strict=True)])
        print(f"factor {factor} min {tmin} agg {agg}: distortion alone {alone['spearman_pooled']:.3f}/"
              f"{alone['spearman_pair']:.3f}/{alone['auroc']:.3f}  +stretch {both['spearman_pooled']:.3f}/"
              f"{both['spearman_pair']:.3f}/{both['auroc']:.3f} c0={c0:.3f} c={np.round(c, 3).tolist()}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
