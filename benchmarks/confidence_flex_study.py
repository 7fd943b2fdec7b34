"""Training-only study (round 10): a more flexible model of the same signals; signals of a good map's residual error.

The product's confidence (:mod:`corrkit.confidence`) is a log-linear model of four smoothed
signals (distortion, residual, commute, fold beyond 0.5), fitted by least squares of
``log(err + 0.002)`` with non-negative weights. Left out by subject it reaches 0.502 pooled
Spearman on the 24 training pairs; the test set (faust45) scores 0.415. The earlier rounds showed
that the gap is the ranking *inside* each pair. This study tries, on the 24 training pairs of
``benchmarks/correction_common.py`` (automatic setting, stored IFM maps, the cached raw signals of
``confidence_fold_study.py features``):

1. more flexible combinations of the same signals (``confidence_flex_fit.py``): monotone ramp
   splines of each log signal, the signals at three smoothing times, pairwise interactions, the
   within-pair ranks next to the levels, and a pairwise rank loss instead of least squares;
2. new signals (``features`` here) that might locate the residual error of a good map:

   - ``lapcomm``: the vertex's row of ``Phi_N (Lambda_N C - C Lambda_M)`` for the refiner's C
     (100 x 100), relative to ``|Phi_M(p2p[j]) Lambda_M|`` (local Laplacian commutativity);
   - ``hires``: the part of the pulled-back first 30 (``hires30``) or 50 (``hires50``) source
     eigenfunctions that the first 100 or 200 target eigenfunctions do not span, per vertex
     (``|Pi Phi_M - Phi_N Phi_N^+ Pi Phi_M|`` row j over ``|Phi_M(p2p[j])|``): the map's roughness
     at high frequency;
   - ``res30``, ``res50``: the product's residual with C truncated to 30 x 30 and 50 x 50;
   - ``ecc``: the mean geodesic distance (sqrt(area)) from j to the 128 anchors (eccentricity);
   - ``stretch``: :func:`corrkit.confidence.stretch_signal`.

    python benchmarks/confidence_flex_study.py features      # caches the new raw signals per pair
    python benchmarks/confidence_flex_fit.py --json benchmarks/results/confidence_flex_train.json
    python benchmarks/confidence_flex_study.py cost          # seconds of a call, HIRES_MODEL against MODEL
    python benchmarks/confidence_flex_study.py suggest-check # every 2nd training pair, HIRES_MODEL and MODEL
    python benchmarks/confidence_flex_study.py suggest-check --all   # then all 24
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_fold_study import cached_training_pairs  # noqa: E402
from correction_maps import store_dir  # noqa: E402

from corrkit.confidence import ConfidenceModel  # noqa: E402


def flex_file(name: str) -> Path:
    """Where the new raw signals of one training pair are cached."""
    return store_dir("ifm", "train") / f"{name}__auto__features_flex.npz"


def _rownorm(X: np.ndarray) -> np.ndarray:
    return np.linalg.norm(X, axis=1)


def new_signals(source, target, p2p: np.ndarray, C: np.ndarray) -> dict[str, np.ndarray]:
    """The new raw signals of the module docstring, ``{name: (n,)}``."""
    from corrkit.confidence import residual_signal, stretch_signal, target_anchors
    from corrkit.constraints import landmark_distances

    kN, kM = C.shape
    lM, phi_M = source.eigenbasis(kM)
    lN, phi_N = target.eigenbasis(kN)
    out: dict[str, np.ndarray] = {}
    matched = phi_M[p2p]
    comm = phi_N @ (lN[:, None] * C - C * lM[None])
    out["lapcomm"] = _rownorm(comm) / np.maximum(_rownorm(matched * lM[None]), 1e-12)
    for kk in (30, 50):
        out[f"res{kk}"] = residual_signal(source, target, p2p, C[:kk, :kk])
    _, phi_N200 = target.eigenbasis(200)
    _, phi_M200 = source.eigenbasis(200)
    for km in (30, 50):
        pulled = phi_M200[p2p, :km]
        base = np.maximum(_rownorm(pulled), 1e-12)
        for kn in (100, 200):
            B = phi_N200[:, :kn]
            coef = B.T @ (target.mass[:, None] * pulled)
            out[f"hires{km}_{kn}"] = _rownorm(pulled - B @ coef) / base
    anchors = target_anchors(target)
    out["ecc"] = (landmark_distances(target, anchors) / np.sqrt(target.area)).mean(0)
    out["stretch"] = stretch_signal(source, target, p2p)
    return out


def deviation_signals(source, target, p2p: np.ndarray) -> dict[str, np.ndarray]:
    """Robust (mean / RMS / median over anchors) absolute deviations of j's anchor distances, ``{name: (n,)}``.

    Where the product's distortion takes the largest *relative* deviation (dominated by the
    nearest anchors), these average the *absolute* deviation ``|d_N(j, a) - d_M(p2p[j], p2p[a])|``
    over the trusted anchors: for a displaced match the deviation towards anchor a is about
    ``|delta| cos(theta_a)``, so the average over anchors in all directions estimates the
    displacement (plus a floor from the anchors' own errors that is the same for every j).
    ``dev_mean``, ``dev_rms``, ``dev_med``: all trusted anchors; ``dev_band``: the mean over those at
    0.05-0.4 sqrt(area) from j; ``cdev_mean``: the mean with the commute-time distance.
    """
    from corrkit.confidence import (
        DISTORTION_OFFSET,
        TRUST_FACTOR,
        TRUST_MIN,
        _row_distances,
        commute_embedding,
        target_anchors,
    )
    from corrkit.constraints import landmark_distances

    anchors = target_anchors(target)
    dN = landmark_distances(target, anchors) / np.sqrt(target.area)
    dM = landmark_distances(source, p2p[anchors]) / np.sqrt(source.area)
    dev = np.abs(dN - dM[:, p2p])
    rel = dev / (DISTORTION_OFFSET + dN)
    own = np.median(rel[:, anchors], axis=0)
    keep = own <= max(TRUST_FACTOR * float(np.median(own)), TRUST_MIN)
    dev, dNk = dev[keep], dN[keep]
    band = (dNk > 0.05) & (dNk < 0.4)
    out = {"dev_mean": dev.mean(0), "dev_rms": np.sqrt((dev ** 2).mean(0)), "dev_med": np.median(dev, axis=0),
           "dev_band": (dev * band).sum(0) / np.maximum(band.sum(0), 1)}
    EN, EM = commute_embedding(target), commute_embedding(source)
    w = min(EN.shape[1], EM.shape[1])
    cN = _row_distances(EN[anchors[keep], :w], EN[:, :w])
    cM = _row_distances(EM[p2p[anchors[keep]], :w], EM[p2p, :w])
    out["cdev_mean"] = np.abs(cN - cM).mean(0) / max(float(np.median(cN)), 1e-12)
    return out


def laplacian_signals(source, target, p2p: np.ndarray) -> dict[str, np.ndarray]:
    """``lapmap``: ``|Delta_N (X_M o p2p) - (Delta_M X_M) o p2p|`` at j; ``xhires``: the coordinates' high pass.

    For an isometry the Laplacian commutes with the map, so the Laplacian of the pulled-back
    source coordinates equals the source's mean-curvature vector at the image: ``lapmap`` is 0
    there, and grows where the map jitters or is locally not isometric. Coordinates in sqrt(area)
    units, unit-area masses (scale-invariant). ``xhires``: ``|(I - Phi_N Phi_N^+) X_M o p2p|`` at j
    (100 target eigenfunctions), minus the same high pass of the target's own coordinates (its
    details, which an exact map carries over), floored at 0.
    """
    XM = source.vertices / np.sqrt(source.area)
    XN = target.vertices / np.sqrt(target.area)
    WN, WM = target.laplacian[0], source.laplacian[0]
    pulled = XM[p2p]
    lapN = (WN @ pulled) / target.mass[:, None]
    lapM = (WM @ XM) / source.mass[:, None]
    B = target.eigenbasis(100)[1]

    def high(X):
        return np.linalg.norm(X - B @ (B.T @ (target.mass[:, None] * X)), axis=1)

    return {"lapmap": np.linalg.norm(lapN - lapM[p2p], axis=1),
            "xhires": np.maximum(high(pulled) - high(XN), 0.0)}


def compute() -> None:
    """Cache the new signals of every cached training pair."""
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    for _spec, name, _raw, pair, maps in cached_training_pairs():
        out = flex_file(name)
        old = dict(np.load(out)) if out.exists() else {}
        if "lapmap" in old:
            continue
        t = time.perf_counter()
        sig = old or new_signals(pair.source, pair.target, maps["p2p"], maps["C"])
        if "dev_mean" not in sig:
            sig.update(deviation_signals(pair.source, pair.target, maps["p2p"]))
        sig.update(laplacian_signals(pair.source, pair.target, maps["p2p"]))
        np.savez(out, **sig)
        print(f"{name}: {time.perf_counter() - t:.1f} s", flush=True)


#: The model before round 10 (distortion, residual, commute, fold beyond 0.5; least squares).
BEFORE = (-3.987, {"distortion": -0.932, "residual": -0.735, "commute": -0.866, "fold": -0.520})
#: The round-10 model (``rank_w+hires`` of ``confidence_flex_fit.py``): won on training left out by
#: subject, not adopted (docs/studies/conf10.md).
HIRES_MODEL = ConfidenceModel(-5.351, {"distortion": -0.758, "residual": -0.942, "commute": -0.812, "fold": -0.404,
                                      "hires": -0.996})


def cost(rounds: int = 3) -> None:
    """Seconds of a confidence call at 5k (080 -> 081), HIRES_MODEL against BEFORE (the product), and the hires signal.

    Fresh shapes per round (the first call solves the geodesic rows), then a second call on the
    same shapes (the app's case after an edit); the two models alternate. The hires signal alone
    at 5k and at 50k (081 remeshed, the map carried over by nearest vertex), its eigenbases
    computed before the clock starts (the pipeline has them).
    """
    import warnings

    from correction_maps import load as load_maps
    from scale import remeshed
    from scipy.spatial import cKDTree

    import corrkit.confidence as cf
    from corrkit.datasets import load_dataset, resolve_dataset
    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    maps = load_maps("ifm", "faust45", "080-081", "auto")
    data = load_dataset("faust_r", cache_shapes=False)
    times: dict[str, list] = {"product first": [], "product again": [], "before first": [], "before again": []}
    for i in range(rounds):
        for label, model in (("product", HIRES_MODEL), ("before", cf.ConfidenceModel(*BEFORE)))[:: 1 - 2 * (i % 2)]:
            source, target = data.load("tr_reg_080"), data.load("tr_reg_081")
            for key in ("first", "again"):
                t = time.perf_counter()
                cf.map_confidence(source, target, maps["p2p"], maps["C"], model=model)
                times[f"{label} {key}"].append(time.perf_counter() - t)
    print(" | ".join(f"{k} {np.median(v):.3f} s" for k, v in times.items()), "(medians, 5k)", flush=True)
    source, small = data.load("tr_reg_080"), data.load("tr_reg_081")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeWarning)
        big = Shape.load(remeshed(resolve_dataset("faust_r") / "tr_reg_081.off", 50000))
    for label, target, p2p in (("5k", small, maps["p2p"]),
                               ("50k", big, maps["p2p"][cKDTree(small.vertices).query(big.vertices)[1]])):
        source.eigenbasis(cf.HIRES_SOURCE_K)
        target.eigenbasis(cf.HIRES_TARGET_K)
        best = []
        for _ in range(3):
            t = time.perf_counter()
            cf.hires_signal(source, target, p2p)
            best.append(time.perf_counter() - t)
        print(f"hires signal at {label} ({target.n_vertices} vertices): {min(best):.3f} s (best of 3)", flush=True)


def suggest_check(out: Path, stride: int = 2, clicks: int = 3) -> None:
    """Suggested clicks on training pairs with HIRES_MODEL and with :data:`BEFORE` (the product).

    ``benchmarks/simulated_user.py``'s suggested placement (fast stage, no ground truth in the
    choice) on every ``stride``-th training pair, records labelled ``hires`` and ``before_hires``.
    """
    import simulated_user as su

    import corrkit.confidence as cf

    product = cf.MODEL
    for label, model in (("hires", HIRES_MODEL), ("before_hires", cf.ConfidenceModel(*BEFORE))):
        cf.MODEL = model
        su.run(["train"], out, ["suggested"], clicks, "fast", {}, 0, "init", label, None, stride=stride)
    cf.MODEL = product
    for label in ("hires", "before_hires"):
        table = su.summary(su.load_records(out, label))["train"]["suggested"]
        print(f"{label}: mean error after 0..{clicks} suggested clicks " + " ".join(f"{v:.1f}" for v in table["mean"])
              + f" ({table['pairs']} pairs)", flush=True)


if __name__ == "__main__":
    if sys.argv[1:] == ["features"]:
        compute()
    elif sys.argv[1:] == ["suggest-check"]:
        from corrkit.threads import set_thread_budget

        set_thread_budget(1)
        suggest_check(Path("benchmarks/results/confidence_flex_suggest_train.jsonl"))
    elif sys.argv[1:] == ["suggest-check", "--all"]:  # the other 12 training pairs too (the records above are kept)
        from corrkit.threads import set_thread_budget

        set_thread_budget(1)
        suggest_check(Path("benchmarks/results/confidence_flex_suggest_train.jsonl"), stride=1)
    elif sys.argv[1:] == ["cost"]:
        cost()
    else:
        raise SystemExit(__doc__)
