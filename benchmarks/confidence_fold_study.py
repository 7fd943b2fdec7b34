"""Training-only study of further confidence signals, cross-validated by subject, and the clean-ground-truth scores.

The product's confidence (:mod:`corrkit.confidence`) is a logistic model on three smoothed
signals (distortion, residual, commute). This study, on the 24 training pairs of
``benchmarks/correction_common.py`` (automatic setting, the stored IFM maps of
``benchmarks/correction_maps.py train``), adds candidates that the earlier studies did not try:

- the map's piecewise-linear Jacobian on each target face (the face's image on the source, lengths
  in sqrt(area) units): ``area``, ``|log|`` of the one-ring's image area over its area (many-to-one
  and tears, at the resolution of a face rather than of a source vertex); ``fold``, the image area
  of the one-ring whose orientation disagrees with the source's vertex normals there, over the
  whole image area (a fold-over; a mirrored map flips every face), raw and beyond the thresholds
  :data:`FOLD_TAUS` after smoothing at :data:`FOLD_TIMES` (the winner, beyond 0.5 at 3e-3, is the
  product's ``fold`` term: :func:`corrkit.confidence.fold_signal`, ``FOLD_THRESHOLD``); ``aniso``, the mean
  ``log((s1 + 0.05) / (s2 + 0.05))`` of the Jacobian's singular values (angle distortion);
  ``collapse``, the share of one-ring faces whose image repeats a vertex;
- ``knnfold``: a coarser fold-over, 1 where the least-squares tangent Jacobian over j's 16 nearest
  neighbours reverses orientation (taken beyond 0.3, 0.5, 0.7 after smoothing, like the product's);
- ``gap``: the geodesic distance from j to its nearest *trusted* anchor of the distortion signal
  (errors grow away from the anchors the map keeps);
- per-pair normalisation of the model's log signals (``centred``: minus the pair's median, with the
  three medians as extra features; ``rank``: per-pair quantiles, with the medians);
- spatially adaptive smoothing: ``max`` of the signal smoothed at 1e-3 and 1e-2; ``edge-aware``
  diffusion (conductances ``1 / (1 + (du / kappa)^2)`` across an edge with ``u`` the product's
  linear predictor at the small time 3e-4);
- the model fitted on the ground-truth rows not flagged by ``faust_gt_check.py`` (``clean fit``).

Every variant is fitted with ``confidence_study.fit_model`` and scored in sample and
leave-one-subject-out (subject = shape // 10; a pair is held out with each of its subjects and
its held-out predictions are averaged), against all rows and against the unflagged rows.

    python benchmarks/confidence_fold_study.py features          # caches the signals per pair
    python benchmarks/confidence_fold_study.py fit --json benchmarks/results/confidence_fold_train.json
    python benchmarks/confidence_fold_study.py cost
    python benchmarks/confidence_fold_study.py suggest-check --stride 2 --clicks 3
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_study import fit_model, scores  # noqa: E402
from correction_common import load_pair, pair_set  # noqa: E402
from correction_maps import load as load_maps  # noqa: E402
from correction_maps import store_dir  # noqa: E402
from gt_flags import clean_vertex_errors  # noqa: E402

BASE = ("distortion", "residual", "commute")
NEW = ("area", "fold", "aniso", "collapse", "gap")
#: Smoothing times and thresholds of the thresholded fold-over signal ``max(0, smoothed fold - tau)``.
FOLD_TIMES = (3e-3, 1e-2, 3e-2)
FOLD_TAUS = (0.3, 0.4, 0.5, 0.6, 0.7)


def face_signals(source, target, p2p: np.ndarray) -> dict[str, np.ndarray]:
    """``area``, ``fold``, ``aniso`` and ``collapse`` per target vertex (see the module docstring)."""
    from corrkit.geometry import vertex_normals

    F = target.faces
    XN = target.vertices / np.sqrt(target.area)
    XM = source.vertices / np.sqrt(source.area)
    e1, e2 = XN[F[:, 1]] - XN[F[:, 0]], XN[F[:, 2]] - XN[F[:, 0]]
    img = p2p[F]
    Y = XM[img]
    E1, E2 = Y[:, 1] - Y[:, 0], Y[:, 2] - Y[:, 0]
    aN = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    nI = np.cross(E1, E2)
    aI = 0.5 * np.linalg.norm(nI, axis=1)
    ref = vertex_normals(source.vertices, source.faces)[img].sum(1)
    flipped = np.einsum("ij,ij->i", nI, ref) < 0
    # the Jacobian's singular values: eigenvalues of G_N^-1 G_I (first fundamental forms of the face and its image)
    gN = np.stack([np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2), np.einsum("ij,ij->i", e2, e2)], 1)
    gI = np.stack([np.einsum("ij,ij->i", E1, E1), np.einsum("ij,ij->i", E1, E2), np.einsum("ij,ij->i", E2, E2)], 1)
    det = np.maximum(gN[:, 0] * gN[:, 2] - gN[:, 1] ** 2, 1e-30)
    tr = (gN[:, 2] * gI[:, 0] - 2 * gN[:, 1] * gI[:, 1] + gN[:, 0] * gI[:, 2]) / det
    dt = np.maximum(gI[:, 0] * gI[:, 2] - gI[:, 1] ** 2, 0.0) / det
    disc = np.sqrt(np.maximum(tr ** 2 / 4 - dt, 0.0))
    s1, s2 = np.sqrt(tr / 2 + disc), np.sqrt(np.maximum(tr / 2 - disc, 0.0))
    aniso_f = np.log((s1 + 0.05) / (s2 + 0.05))
    collapse_f = (img[:, 0] == img[:, 1]) | (img[:, 1] == img[:, 2]) | (img[:, 0] == img[:, 2])
    n = target.n_vertices

    def ring(values: np.ndarray) -> np.ndarray:
        return np.bincount(F.ravel(), np.repeat(values, 3), minlength=n)

    ringN, ringI = ring(aN), ring(aI)
    return {"area": np.abs(np.log(np.maximum(ringI / np.maximum(ringN, 1e-30), 0.05))),
            "fold": ring(aI * flipped) / np.maximum(ringI, 1e-30),
            "aniso": ring(aN * aniso_f) / np.maximum(ringN, 1e-30),
            "collapse": ring(aN * collapse_f) / np.maximum(ringN, 1e-30)}


def knn_fold_signal(source, target, p2p: np.ndarray, k: int = 16) -> np.ndarray:
    """1 where the least-squares tangent Jacobian over j's ``k`` nearest target neighbours reverses orientation, else 0.

    A coarser-scale fold-over than the product's one-ring test: the neighbours' offsets in j's
    tangent plane against their images' offsets in the source's tangent plane at ``p2p[j]``; the
    sign of ``det(B^T A)`` is the orientation of the fitted linear map. Windings as in
    :func:`corrkit.confidence.fold_signal`.
    """
    from scipy.spatial import cKDTree

    from corrkit.confidence import orientation_sign
    from corrkit.geometry import tangent_frames, vertex_normals

    XN, XM = target.vertices, source.vertices
    nN = vertex_normals(XN, target.faces) * orientation_sign(target)
    nM = vertex_normals(XM, source.faces)[p2p] * orientation_sign(source)
    t1N, t2N = tangent_frames(nN)
    t1M, t2M = tangent_frames(nM)
    idx = cKDTree(XN).query(XN, k + 1)[1][:, 1:]
    dN = XN[idx] - XN[:, None]
    dM = XM[p2p[idx]] - XM[p2p][:, None]
    A = np.stack([np.einsum("nkc,nc->nk", dN, t1N), np.einsum("nkc,nc->nk", dN, t2N)], 2)
    B = np.stack([np.einsum("nkc,nc->nk", dM, t1M), np.einsum("nkc,nc->nk", dM, t2M)], 2)
    BA = np.einsum("nki,nkj->nij", B, A)
    return (np.linalg.det(BA) < 0).astype(float)


def gap_signal(target, anchors: np.ndarray, rel: np.ndarray, pinned=None) -> np.ndarray:
    """Geodesic distance (sqrt(area)) from each target vertex to its nearest trusted anchor; ``rel (a, n)``."""
    from corrkit.confidence import TRUST_FACTOR, TRUST_MIN
    from corrkit.constraints import landmark_distances

    own = np.median(rel[:, anchors], axis=0)
    keep = own <= max(TRUST_FACTOR * float(np.median(own)), TRUST_MIN)
    if pinned is not None:
        keep |= np.isin(anchors, pinned)
    dN = landmark_distances(target, anchors[keep]) / np.sqrt(target.area)
    return dN.min(0)


def raw_signals(source, target, p2p, C) -> dict[str, np.ndarray]:
    """The product's three raw signals and the new ones, ``{name: (n,)}``."""
    from corrkit.confidence import DISTORTION_OFFSET, confidence_features, target_anchors
    from corrkit.constraints import landmark_distances

    out = confidence_features(source, target, p2p, C, which=BASE)
    anchors = target_anchors(target)
    dN = landmark_distances(target, anchors) / np.sqrt(target.area)
    dM = landmark_distances(source, p2p[anchors]) / np.sqrt(source.area)
    rel = np.abs(dN - dM[:, p2p]) / (DISTORTION_OFFSET + dN)
    out["gap"] = gap_signal(target, anchors, rel)
    out.update(face_signals(source, target, p2p))
    return out


def _feature_file(name: str) -> Path:
    return store_dir("ifm", "train") / f"{name}__auto__features_fold.npz"


def compute(set_name: str = "train") -> None:
    """Cache the raw signals, all-row and clean-row errors of every training pair."""
    for spec in pair_set(set_name):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        out = _feature_file(name)
        maps = load_maps("ifm", set_name, name, "auto")
        if maps is None or out.exists():
            continue
        p = load_pair(spec)
        t = time.perf_counter()
        raw = raw_signals(p.source, p.target, maps["p2p"], maps["C"])
        verts, err = p.vertex_errors(maps["p2p"])
        cverts, cerr = clean_vertex_errors(p, spec, maps["p2p"])
        np.savez(out, verts=verts, err=err, cverts=cverts, cerr=cerr, **raw)
        print(f"{name}: {time.perf_counter() - t:.1f} s, {len(verts) - len(cverts)} vertices without a clean row",
              flush=True)


def _edge_aware(target, f: np.ndarray, guide: np.ndarray, kappa: float, time_: float) -> np.ndarray:
    """``(M + t W_g)^-1 M f`` with the cotan weights scaled by ``1 / (1 + ((g_i - g_j) / kappa)^2)``."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    W = target.laplacian[0].tocoo()
    off = W.row != W.col
    r, c, w = W.row[off], W.col[off], W.data[off] / (1 + ((guide[W.row[off]] - guide[W.col[off]]) / kappa) ** 2)
    n = target.n_vertices
    Wg = sp.coo_matrix((w, (r, c)), shape=(n, n)).tocsr()
    Wg = Wg - sp.diags(np.asarray(Wg.sum(1)).ravel())
    t = time_ * target.area / target.mean_edge_length ** 2 * (target.mean_edge_length * target.scale) ** 2
    S = (sp.diags(target.mass) + t * Wg).tocsc()
    return splu(S).solve(target.mass[:, None] * f)


def cached_training_pairs():
    """Per training pair whose signals are cached: ``(spec, name, raw signals, pair, automatic IFM maps)``."""
    for spec in pair_set("train"):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        path = _feature_file(name)
        if not path.exists():
            continue
        with np.load(path) as d:
            raw = {k: d[k] for k in d.files}
        yield spec, name, raw, load_pair(spec), load_maps("ifm", "train", name, "auto")


def load_all() -> list[dict]:
    """Per training pair: smoothed signals (several variants) at its error vertices, and the errors."""
    from corrkit.confidence import _EPS, MODEL, smooth_signals

    data = []
    for spec, name, raw, pair, maps in cached_training_pairs():
        S, T = pair.source, pair.target
        names = list(BASE + NEW)
        sm = smooth_signals(T, {k: raw[k] for k in names})
        lo = smooth_signals(T, {k: raw[k] for k in BASE}, 1e-3)
        hi = smooth_signals(T, {k: raw[k] for k in BASE}, 1e-2)
        fine = smooth_signals(T, {k: raw[k] for k in BASE}, 3e-4)
        for k in BASE:
            sm[f"{k}@max"] = np.maximum(lo[k], hi[k])
        guide = MODEL(fine)
        guide = np.log(np.clip(1 - guide, 1e-6, 1)) - np.log(np.clip(guide, 1e-6, 1))  # the predictor -z
        stack = np.stack([raw[k] for k in BASE], 1)
        for kappa in (0.5, 1.0, 2.0):
            ea = np.maximum(_edge_aware(T, stack, guide, kappa, 3e-3), 0.0)
            for i, k in enumerate(BASE):
                sm[f"{k}@edge{kappa:g}"] = ea[:, i]
        knn = smooth_signals(T, {"k": knn_fold_signal(S, T, maps["p2p"])})["k"]
        sm["knnfold"] = knn
        for tau in (0.3, 0.5, 0.7):
            sm[f"knnfold>{tau:g}"] = np.maximum(knn - tau, 0.0)
        for t in FOLD_TIMES:
            coarse = smooth_signals(T, {"fold": raw["fold"]}, t)["fold"]
            for tau in FOLD_TAUS:
                sm[f"fold>{tau:g}@{t:g}"] = np.maximum(coarse - tau, 0.0)
        verts, cverts = raw["verts"], raw["cverts"]
        logs = {k: np.log(_EPS + v) for k, v in sm.items()}
        data.append({"spec": spec, "name": name, "subjects": {spec[0] // 10, spec[1] // 10}, "logs": logs,
                     "verts": verts, "err": raw["err"], "cverts": cverts, "cerr": raw["cerr"]})
        print(f"# {name} loaded", file=sys.stderr, flush=True)
    return data


def _design(rec: dict, variant: str, names: list[str], clean: bool) -> np.ndarray:
    """The log-feature matrix of one pair at its (clean) error vertices for a variant."""
    from scipy.stats import rankdata

    verts = rec["cverts"] if clean else rec["verts"]
    cols = [rec["logs"][n] for n in names]
    if variant in ("centred", "rank"):
        med = [np.full(len(c), np.median(c)) for c in cols]
        if variant == "centred":
            cols = [c - m for c, m in zip(cols, med, strict=True)]
        else:
            cols = [rankdata(c) / len(c) for c in cols]
        cols = cols + med
    return np.stack([c[verts] for c in cols], 1)


def _score(data, preds, clean: bool) -> dict:
    return scores([(u, rec["cerr"] if clean else rec["err"]) for rec, u in zip(data, preds, strict=True)])


def fit_target(X: np.ndarray, err: np.ndarray, target: str) -> tuple[float, np.ndarray]:
    """``confidence_study.fit_model`` with another regression target than ``log(err + 0.002)``.

    ``log:OFFSET``: ``log(err + OFFSET)``; ``rank``: the pooled rank of the error (what the
    Spearman score measures); the calibration to ``P(err <= 0.05)`` is the same logistic step.
    """
    from confidence_study import BAD, fit_logistic
    from scipy.optimize import lsq_linear
    from scipy.stats import rankdata

    if target == "log:0.002":
        return fit_model(X, err)
    y = rankdata(err) / len(err) if target == "rank" else np.log(err + float(target.split(":")[1]))
    A = np.hstack([np.ones((len(X), 1)), X])
    lb = np.r_[-np.inf, np.zeros(X.shape[1])]
    w = lsq_linear(A, y, bounds=(lb, np.full(A.shape[1], np.inf))).x
    a = fit_logistic((A @ w)[:, None], (err <= BAD).astype(float))
    return float(a[0] + a[1] * w[0]), a[1] * w[1:]


def evaluate_variant(data, label: str, names: list[str], variant: str = "plain", fit_clean: bool = False,
                     target: str = "log:0.002") -> dict:
    """In-sample and leave-one-subject-out scores (all rows, clean rows) of one fitted variant."""

    def fit(recs):
        X = np.concatenate([_design(r, variant, names, fit_clean) for r in recs])
        E = np.concatenate([r["cerr"] if fit_clean else r["err"] for r in recs])
        return fit_target(X, E, target)

    def predict(model, rec, clean):
        c0, c = model
        return -(c0 + _design(rec, variant, names, clean) @ c)

    full = fit(data)
    result = {"label": label, "signals": names, "variant": variant, "fit_clean": fit_clean, "target": target,
              "intercept": full[0], "coefficients": [float(x) for x in full[1]]}
    subjects = sorted(set().union(*(r["subjects"] for r in data)))
    folds = {s: fit([r for r in data if s not in r["subjects"]]) for s in subjects}
    for clean in (False, True):
        tag = "clean" if clean else "all"
        result[f"in_{tag}"] = _score(data, [predict(full, r, clean) for r in data], clean)
        oof = [np.mean([predict(folds[s], r, clean) for s in r["subjects"]], axis=0) for r in data]
        result[f"cv_{tag}"] = _score(data, oof, clean)
        intra = [i for i, r in enumerate(data) if len(r["subjects"]) == 1]
        result[f"cv_intra_{tag}"] = _score([data[i] for i in intra], [oof[i] for i in intra], clean)
    return result


def _fmt(sc: dict) -> str:
    return f"{sc['spearman_pooled']:.3f}/{sc['spearman_pair']:.3f}/{sc['auroc']:.3f}"


def fit_all(json_out: str | None) -> None:
    """Every variant of the module docstring, one line each."""
    data = load_all()
    base = list(BASE)
    runs = [("product signals (distortion, residual, commute)", base, "plain", False)]
    runs += [(f"+ {n}", base + [n], "plain", False) for n in NEW]
    runs += [("+ area, fold, aniso, collapse", base + ["area", "fold", "aniso", "collapse"], "plain", False),
             ("+ all five", base + list(NEW), "plain", False),
             ("per-pair centred logs + pair medians", base, "centred", False),
             ("per-pair ranks + pair medians", base, "rank", False),
             ("smoothing: max of 1e-3 and 1e-2", [f"{k}@max" for k in BASE], "plain", False)]
    runs += [(f"smoothing: edge-aware, kappa {kappa:g}", [f"{k}@edge{kappa:g}" for k in BASE], "plain", False)
             for kappa in (0.5, 1.0, 2.0)]
    runs += [("product signals, fitted on clean rows", base, "plain", True)]
    runs += [(f"+ fold beyond {tau:g} (smoothed {t:g})", base + [f"fold>{tau:g}@{t:g}"], "plain", False)
             for t in FOLD_TIMES for tau in FOLD_TAUS]
    fold = "fold>0.5@0.003"  # the chosen form (the middle of the plateau above), then with the others
    runs += [(f"+ fold beyond 0.5, + {n}", base + [fold, n], "plain", False) for n in NEW if n != "fold"]
    runs += [("+ fold beyond 0.5, fitted on clean rows", base + [fold], "plain", True)]
    runs += [(f"+ 16-neighbour fold{label}", base + [f"knnfold{key}"], "plain", False)
             for label, key in (("", ""), (" beyond 0.3", ">0.3"), (" beyond 0.5", ">0.5"), (" beyond 0.7", ">0.7"))]
    runs += [(f"the model + 16-neighbour fold beyond {tau:g}", base + [fold, f"knnfold>{tau:g}"], "plain", False)
             for tau in (0.3, 0.5, 0.7)]
    runs = [(*r, "log:0.002") for r in runs]
    runs += [(f"product signals, regression target {t}", base, "plain", False, t)
             for t in ("log:0.0005", "log:0.005", "log:0.01", "log:0.02", "rank")]
    print(f"{len(data)} training maps; scores pooled / per pair / AUROC: in sample (all rows), leave-one-subject-out "
          "(all rows, clean rows, and the one-subject pairs' clean rows)")
    results = []
    for name in list(BASE + NEW):
        sc = scores([(r["logs"][name][r["verts"]], r["err"]) for r in data])
        print(f"alone: {name:10s} {_fmt(sc)}")
    for label, names, variant, fit_clean, target in runs:
        if any(n not in data[0]["logs"] for n in names):
            continue
        r = evaluate_variant(data, label, names, variant, fit_clean, target)
        results.append(r)
        print(f"{label:52s} in {_fmt(r['in_all'])} | cv {_fmt(r['cv_all'])} | cv clean {_fmt(r['cv_clean'])} | "
              f"cv intra clean {_fmt(r['cv_intra_clean'])} | c0={r['intercept']:.3f} "
              f"c={np.round(r['coefficients'], 3).tolist()}", flush=True)
    if json_out:
        Path(json_out).write_text(json.dumps(results, indent=1))


def cost() -> None:
    """Seconds of the face signals and the gap signal at 5k (080 -> 081) and at 50k (081 remeshed)."""
    import warnings

    from scale import remeshed
    from scipy.spatial import cKDTree

    from corrkit.confidence import target_anchors
    from corrkit.constraints import landmark_distances
    from corrkit.datasets import load_dataset, resolve_dataset
    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape

    maps = load_maps("ifm", "faust45", "080-081", "auto")
    data = load_dataset("faust_r", cache_shapes=False)
    source, small = data.load("tr_reg_080"), data.load("tr_reg_081")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeWarning)
        big = Shape.load(remeshed(resolve_dataset("faust_r") / "tr_reg_081.off", 50000))
    from corrkit.confidence import fold_signal, map_confidence

    for label, target, p2p in (("5k", small, maps["p2p"]),
                               ("50k", big, maps["p2p"][cKDTree(small.vertices).query(big.vertices)[1]])):
        best, fold = [], []
        for _ in range(3):
            t = time.perf_counter()
            face_signals(source, target, p2p)
            best.append(time.perf_counter() - t)
            t = time.perf_counter()
            fold_signal(source, target, p2p)
            fold.append(time.perf_counter() - t)
        map_confidence(source, target, p2p)  # warm: solvers, anchor rows, smoother
        t = time.perf_counter()
        map_confidence(source, target, p2p)
        whole = time.perf_counter() - t
        anchors = target_anchors(target)
        landmark_distances(target, anchors)  # cached in the product's distortion signal
        t = time.perf_counter()
        landmark_distances(target, anchors)
        gap = time.perf_counter() - t
        print(f"{label} ({target.n_vertices} vertices): the product's fold signal {min(fold):.3f} s, all four face "
              f"signals {min(best):.3f} s (best of 3); gap signal's rows (cached) {gap:.3f} s; a warm map_confidence "
              f"call (the product, fold included) {whole:.3f} s", flush=True)


def suggest_check(out: Path, stride: int, clicks: int) -> None:
    """Suggested clicks on training pairs with the product's confidence and with the model before the fold signal.

    ``benchmarks/simulated_user.py``'s suggested placement (fast stage, no ground truth in the
    choice) on every ``stride``-th training pair, once with :data:`corrkit.confidence.MODEL` and once
    with ``confidence_study.PREVIOUS`` (records labelled ``fold`` and ``before_fold`` in ``out``).
    """
    import simulated_user as su
    from confidence_study import PREVIOUS

    import corrkit.confidence as cf

    product = cf.MODEL
    for label, model in (("fold", product), ("before_fold", cf.ConfidenceModel(PREVIOUS[2], PREVIOUS[1]))):
        cf.MODEL = model
        su.run(["train"], out, ["suggested"], clicks, "fast", {}, 0, "init", label, None, stride=stride)
    cf.MODEL = product
    for label in ("fold", "before_fold"):
        table = su.summary(su.load_records(out, label))["train"]["suggested"]
        print(f"{label}: mean error after 0..{clicks} suggested clicks "
              + " ".join(f"{v:.1f}" for v in table["mean"]) + f" ({table['pairs']} pairs; median "
              + " ".join(f"{v:.1f}" for v in table["median"]) + ")", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=["features", "fit", "cost", "suggest-check"])
    ap.add_argument("set", nargs="?", default="train")
    ap.add_argument("--json")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/confidence_fold_suggest_train.jsonl"))
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--clicks", type=int, default=3)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    if args.command == "features":
        compute()
    elif args.command == "fit":
        fit_all(args.json)
    elif args.command == "suggest-check":
        suggest_check(args.out, args.stride, args.clicks)
    else:
        cost()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
