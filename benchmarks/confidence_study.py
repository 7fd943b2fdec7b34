"""The confidence study: which signals predict the per-vertex error of a map, and how to combine them.

Reads the maps stored by ``benchmarks/correction_maps.py``, computes every raw signal of
:func:`corrkit.confidence.confidence_features` once per map (kept beside the maps), and then:

- ``features SET``: compute and store the raw signals and the true per-vertex errors of a set (and
  ``distortion_untrusted``, the distortion signal with every anchor trusted, for comparison);
- ``fit``: on the TRAINING pairs only (both settings), score each signal alone at several smoothing
  times, fit the logistic model ``P(error <= 0.05)`` on ``log(eps + smoothed signal)`` of chosen
  signals, and print the coefficients to put in :data:`corrkit.confidence.MODEL`;
- ``evaluate SET``: score :func:`corrkit.confidence.map_confidence` (the product's model) against
  the true error: Spearman rank correlation of (1 - confidence) with the geodesic error, per pair
  (mean over pairs) and pooled over all vertices, and the AUROC of (1 - confidence) for detecting
  vertices with error > 0.05 sqrt(area) (pooled);
- ``cost SET``: seconds per confidence call, the product's model against the previous one.

    python benchmarks/confidence_study.py features train --method ifm
    python benchmarks/confidence_study.py fit --method ifm --json benchmarks/results/confidence_fit.json
    python benchmarks/confidence_study.py evaluate faust45 --method ifm --settings auto
    python benchmarks/confidence_study.py cost faust45 --pairs 10
    python benchmarks/confidence_study.py cost-large --size 50000
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import load_pair, pair_set  # noqa: E402
from correction_maps import load as load_maps  # noqa: E402
from correction_maps import store_dir  # noqa: E402

BAD = 0.05  # an error above this (sqrt(area) units) is a wrong match


def _pair_name(spec) -> str:
    return spec if isinstance(spec, str) else f"{spec[0]:03d}-{spec[1]:03d}"


#: Version of the stored signals: 2 = 128 distortion anchors and the residual signal (1: 64 anchors).
FEATURE_VERSION = 2


def feature_file(method: str, set_name: str, pair: str, setting: str) -> Path:
    suffix = "" if FEATURE_VERSION == 1 else f"_v{FEATURE_VERSION}"
    return store_dir(method, set_name) / f"{pair}__{setting}__features{suffix}.npz"


def compute_features(set_name: str, method: str, settings: list[str]) -> None:
    """Raw signals and true per-vertex errors of every stored map of ``set_name``."""
    from corrkit.confidence import ANCHORS, confidence_features, distortion_signal, target_anchors

    for spec in pair_set(set_name):
        name = _pair_name(spec)
        p = None
        for setting in settings:
            maps = load_maps(method, set_name, name, setting)
            out = feature_file(method, set_name, name, setting)
            if maps is None or out.exists():
                continue
            p = p or load_pair(spec)
            t = time.perf_counter()
            lm = maps["landmarks"] if len(maps["landmarks"]) else None
            history = list(maps["history"][:-1]) if len(maps["history"]) > 1 else []
            feats = confidence_features(p.source, p.target, maps["p2p"], maps["C"], lm, history)
            # the distortion signal without the anchor trust test, to compare the two on the training pairs
            feats["distortion_untrusted"] = distortion_signal(
                p.source, p.target, maps["p2p"], target_anchors(p.target, ANCHORS, lm), trust=None)
            verts, err = p.vertex_errors(maps["p2p"])
            np.savez(out, verts=verts, err=err, **feats)
            print(f"{set_name} {name} {setting}: {time.perf_counter() - t:.1f} s", flush=True)


def load_features(method: str, set_name: str, settings: list[str]):
    """``[(pair spec, setting, {signal: (n,)}, verts, err)]`` of the stored signals."""
    out = []
    for spec in pair_set(set_name):
        for setting in settings:
            path = feature_file(method, set_name, _pair_name(spec), setting)
            if path.exists():
                with np.load(path) as d:
                    feats = {k: d[k] for k in d.files if k not in ("verts", "err")}
                    out.append((spec, setting, feats, d["verts"], d["err"]))
    return out


def auroc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for the ``positive`` class (Mann-Whitney, ties averaged)."""
    from scipy.stats import rankdata

    pos = np.asarray(positive, bool)
    n1, n0 = int(pos.sum()), int((~pos).sum())
    if n1 == 0 or n0 == 0:
        return float("nan")
    r = rankdata(score)
    return float((r[pos].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import spearmanr

    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(spearmanr(a, b).statistic)


def scores(records: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Spearman (per pair mean, pooled) and pooled AUROC of ``(uncertainty, error)`` records."""
    per_pair = [spearman(u, e) for u, e in records]
    U = np.concatenate([u for u, _ in records])
    E = np.concatenate([e for _, e in records])
    return {"spearman_pair": float(np.nanmean(per_pair)), "spearman_pooled": spearman(U, E),
            "auroc": auroc(U, E > BAD), "bad_fraction": float(np.mean(E > BAD)), "pairs": len(records)}


def _smoothed(spec, feats: dict, time_: float, cache: dict) -> dict:
    from corrkit.confidence import smooth_signals

    key = _pair_name(spec)
    if key not in cache:
        cache[key] = load_pair(spec).target
    return smooth_signals(cache[key], feats, time_)


def fit_logistic(X: np.ndarray, y: np.ndarray, l2: float = 1e-3, iterations: int = 50) -> np.ndarray:
    """Logistic regression ``P(y=1) = sigmoid([1, X] w)`` by Newton's method with a small ridge; returns ``w``."""
    A = np.hstack([np.ones((len(X), 1)), X])
    w = np.zeros(A.shape[1])
    for _ in range(iterations):
        z = np.clip(A @ w, -50, 50)
        p = 1 / (1 + np.exp(-z))
        g = A.T @ (p - y) / len(y) + l2 * np.r_[0, w[1:]]
        H = (A * (p * (1 - p))[:, None]).T @ A / len(y) + l2 * np.diag(np.r_[0, np.ones(len(w) - 1)])
        step = np.linalg.solve(H, g)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    return w


def fit_model(X: np.ndarray, err: np.ndarray) -> tuple[float, np.ndarray]:
    """The model's ``(intercept, coefficients)`` from log-signals ``X (N, s)`` and true errors ``err (N,)``.

    Two steps: a least-squares fit of ``log(err + 0.002)`` on ``X`` with every coefficient >= 0 (a
    larger signal never predicts a smaller error), then a one-dimensional logistic calibration of
    that prediction to ``P(err <= 0.05)``; the product is one logistic model on ``X``.
    """
    from scipy.optimize import lsq_linear

    y = np.log(err + 0.002)
    A = np.hstack([np.ones((len(X), 1)), X])
    lb = np.r_[-np.inf, np.zeros(X.shape[1])]
    w = lsq_linear(A, y, bounds=(lb, np.full(A.shape[1], np.inf))).x
    pred = A @ w
    a = fit_logistic(pred[:, None], (err <= BAD).astype(float))
    return float(a[0] + a[1] * w[0]), a[1] * w[1:]


def fit(method: str, settings: list[str], times: list[float], combos: list[list[str]], json_out: str | None):
    """Single-signal scores and logistic fits on the training pairs (see the module docstring)."""
    from corrkit.confidence import _EPS

    data = load_features(method, "train", settings)
    print(f"{len(data)} training maps ({', '.join(settings)})")
    shapes: dict = {}
    report: dict = {"method": method, "settings": settings, "single": {}, "fits": []}
    for t in times:
        smoothed = [(_smoothed(spec, f, t, shapes) if t > 0 else f) for spec, _, f, _, _ in data]
        for name in data[0][2]:
            recs = [(sm[name][verts], err) for sm, (_, _, _, verts, err) in zip(smoothed, data, strict=True)]
            sc = scores(recs)
            report["single"][f"{name}@{t:g}"] = sc
            print(f"t={t:g} {name:12s} spearman pair {sc['spearman_pair']:.3f} pooled {sc['spearman_pooled']:.3f} "
                  f"auroc {sc['auroc']:.3f}", flush=True)
        for combo in combos:
            X = np.concatenate([np.stack([np.log(_EPS + sm[n][verts]) for n in combo], 1)
                                for sm, (_, _, _, verts, _) in zip(smoothed, data, strict=True)])
            E = np.concatenate([err for *_, err in data])
            c0, c = fit_model(X, E)
            recs, i = [], 0
            for _, _, _, verts, err in data:
                z = c0 + X[i:i + len(verts)] @ c
                recs.append((-z, err))
                i += len(verts)
            sc = scores(recs)
            # the same fit scored on the one-subject pairs (like the faust45 test set) and the cross-subject ones
            intra = set(pair_set("train_intra"))
            sub = {name: scores([r for r, (spec, *_) in zip(recs, data, strict=True) if (spec in intra) == want])
                   for name, want in (("intra", True), ("inter", False))}
            report["fits"].append({"time": t, "signals": combo, "intercept": c0,
                                   "coefficients": dict(zip(combo, map(float, c), strict=True)), **sc,
                                   "subsets": sub})
            print(f"t={t:g} fit {'+'.join(combo):40s} spearman pair {sc['spearman_pair']:.3f} pooled "
                  f"{sc['spearman_pooled']:.3f} auroc {sc['auroc']:.3f}  c0={c0:.3f} c={np.round(c, 3).tolist()}"
                  f"  intra {sub['intra']['spearman_pooled']:.3f}/{sub['intra']['spearman_pair']:.3f}/"
                  f"{sub['intra']['auroc']:.3f}", flush=True)
    if json_out:
        Path(json_out).write_text(json.dumps(report, indent=1))


#: The model before the fold-over signal (128 anchors, distortion + residual + commute), for
#: ``--previous`` and the cost comparison. (Until the fold signal: the model before the commute
#: signal, ``(128, {"distortion": -2.223, "residual": -1.390}, -1.725)``, which the ``*_v2.json``
#: results score; until the commute signal: the model before the residual signal, 64 anchors,
#: ``(64, {"distortion": -2.778, "stretch": -0.596}, -1.785)``, which the ``*_previous.json`` results of
#: that time score.)
PREVIOUS = (128, {"distortion": -1.661, "residual": -0.801, "commute": -1.185}, -2.175)


def evaluate(set_name: str, method: str, settings: list[str], json_out: str | None, previous: bool = False) -> dict:
    """Score the product's :func:`corrkit.confidence.map_confidence` on the stored maps of ``set_name``.

    ``previous``: score :data:`PREVIOUS` (the model before the fold-over signal) instead. FAUST_r
    sets are also scored over the ground-truth rows not flagged by ``benchmarks/faust_gt_check.py``
    (``clean``; :mod:`gt_flags`).
    """
    from gt_flags import clean_vertex_errors

    import corrkit.confidence as cf

    model = None
    if previous:
        cf.ANCHORS = PREVIOUS[0]
        model = cf.ConfidenceModel(PREVIOUS[2], PREVIOUS[1])

    def map_confidence(*args):
        return cf.map_confidence(*args, model=model)

    result = {"set": set_name, "method": method, "settings": {}}
    for setting in settings:
        recs, per_pair, clean = [], [], []
        for spec in pair_set(set_name):
            name = _pair_name(spec)
            maps = load_maps(method, set_name, name, setting)
            if maps is None:
                continue
            p = load_pair(spec)
            lm = maps["landmarks"] if len(maps["landmarks"]) else None
            history = list(maps["history"][:-1]) if len(maps["history"]) > 1 else []
            t = time.perf_counter()
            conf = map_confidence(p.source, p.target, maps["p2p"], maps["C"], lm, history)
            secs = time.perf_counter() - t
            verts, err = p.vertex_errors(maps["p2p"])
            recs.append((1 - conf[verts], err))
            cverts, cerr = clean_vertex_errors(p, spec, maps["p2p"])
            clean.append((1 - conf[cverts], cerr))
            per_pair.append({"pair": name, "mean_error": float(maps["mean_error"]), "seconds": secs,
                             "spearman": spearman(1 - conf[verts], err), "mean_confidence": float(conf.mean())})
            print(f"{set_name} {setting} {name}: error {1000 * float(maps['mean_error']):.1f} spearman "
                  f"{per_pair[-1]['spearman']:.3f} mean confidence {conf.mean():.3f} ({secs:.2f} s)", flush=True)
        sc, sc_clean = scores(recs), scores(clean)
        result["settings"][setting] = {**sc, "clean": sc_clean, "per_pair": per_pair}
        print(f"{set_name} {setting}: spearman per pair {sc['spearman_pair']:.3f}, pooled {sc['spearman_pooled']:.3f}, "
              f"AUROC {sc['auroc']:.3f} ({sc['pairs']} pairs, {100 * sc['bad_fraction']:.1f} % of vertices > 0.05); "
              f"without the flagged ground-truth rows: spearman per pair {sc_clean['spearman_pair']:.3f}, pooled "
              f"{sc_clean['spearman_pooled']:.3f}, AUROC {sc_clean['auroc']:.3f}")
    if json_out:
        Path(json_out).write_text(json.dumps(result, indent=1))
    return result


def cost(set_name: str, method: str, pairs: int, json_out: str | None) -> dict:
    """Seconds per :func:`map_confidence` call, the product's model against :data:`PREVIOUS`, in one process.

    For each of the first ``pairs`` stored automatic-setting maps, both models run on freshly loaded
    shapes (``first``: the target's anchor distances are solved too) and then on an earlier map of
    the same run on the same shapes (``again``: the target's rows and smoother cached, the source's
    rows solved for the new anchor images, as after an edit in the app's session); the order of
    the two models alternates per pair so the machine's load affects both alike. For the product's
    model, also on fresh shapes: ``prepare`` (:meth:`corrkit.rematch.PairSession.prepare_confidence`,
    which the session runs once per pair) and ``after_prepare``, the first map's call after it.
    """
    import corrkit.confidence as cf
    from corrkit.rematch import PairSession

    product = (cf.ANCHORS, dict(cf.MODEL.coefficients), cf.MODEL.intercept)
    times: dict = {"product": {"first": [], "again": [], "prepare": [], "after_prepare": []},
                   "previous": {"first": [], "again": []}}
    for i, spec in enumerate(pair_set(set_name)[:pairs]):
        maps = load_maps(method, set_name, _pair_name(spec), "auto")
        if maps is None:
            continue
        order = [("product", product), ("previous", PREVIOUS)]
        for label, (anchors, coefficients, intercept) in order[::1 if i % 2 == 0 else -1]:
            p = load_pair(spec)
            cf.ANCHORS = anchors
            model = cf.ConfidenceModel(intercept, coefficients)
            earlier = maps["history"][0] if len(maps["history"]) > 1 else maps["p2p"]
            for key, p2p in (("first", maps["p2p"]), ("again", earlier)):
                t = time.perf_counter()
                cf.map_confidence(p.source, p.target, p2p, maps["C"], model=model)
                times[label][key].append(time.perf_counter() - t)
        cf.ANCHORS = product[0]
        p = load_pair(spec)
        for shape in (p.source, p.target):  # a session's prepare() has the eigenbases already
            shape.eigenbasis(max(maps["C"].shape))
        t = time.perf_counter()
        PairSession(p.source, p.target, threads=1).prepare_confidence()
        times["product"]["prepare"].append(time.perf_counter() - t)
        t = time.perf_counter()
        cf.map_confidence(p.source, p.target, maps["p2p"], maps["C"])
        times["product"]["after_prepare"].append(time.perf_counter() - t)
        print(f"{_pair_name(spec)}: " + ", ".join(f"{k} {v['first'][-1]:.2f}/{v['again'][-1]:.2f} s"
                                                for k, v in times.items())
              + f"; product after prepare_confidence ({times['product']['prepare'][-1]:.2f} s) "
              f"{times['product']['after_prepare'][-1]:.2f} s", flush=True)
    out = {k: {key: float(np.median(v)) for key, v in d.items()} for k, d in times.items()}
    out["pairs"] = len(times["product"]["first"])
    print(f"median seconds (first call / again): product {out['product']['first']:.2f} / "
          f"{out['product']['again']:.2f}, previous {out['previous']['first']:.2f} / {out['previous']['again']:.2f}; "
          f"product after prepare_confidence ({out['product']['prepare']:.2f} s): "
          f"{out['product']['after_prepare']:.2f}")
    if json_out:
        Path(json_out).write_text(json.dumps(out, indent=1))
    return out


def cost_large(size: int, json_out: str | None) -> dict:
    """Seconds per confidence call at ``size`` target vertices, the product's model against :data:`PREVIOUS`.

    FAUST_r 080 (5k) -> 081 remeshed to about ``size`` vertices (``benchmarks/scale.py``'s remesher,
    cached); the map is the stored faust45 IFM map of 080 -> 081 carried to the remeshed target by
    nearest vertex, and the second call takes the run's earliest stored map the same way. No
    ``C`` is passed (the residual fits one at size 50), so a call does a little more than in a
    session. ``first``: fresh shapes (solvers factorised, the target's anchor rows solved);
    ``again``: the other map on the same shapes. For the product's model, also on fresh shapes:
    ``prepare``, :meth:`corrkit.rematch.PairSession.prepare_confidence` (what the session now does
    once per pair), and ``after_prepare``, the first map's call after it.
    """
    import warnings

    from scale import remeshed
    from scipy.spatial import cKDTree

    import corrkit.confidence as cf
    from corrkit.datasets import load_dataset, resolve_dataset
    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape

    maps = load_maps("ifm", "faust45", "080-081", "auto")
    if maps is None:
        raise SystemExit("run benchmarks/correction_maps.py faust45 --settings auto first")
    data = load_dataset("faust_r", cache_shapes=False)
    small = data.load("tr_reg_081")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeWarning)
        big = Shape.load(remeshed(resolve_dataset("faust_r") / "tr_reg_081.off", size))
    nearest = cKDTree(small.vertices).query(big.vertices)[1]
    first_map, earlier = maps["p2p"][nearest], maps["history"][0][nearest]
    product = (cf.ANCHORS, dict(cf.MODEL.coefficients), cf.MODEL.intercept)
    out: dict = {"target_vertices": big.n_vertices}
    for label, (anchors, coefficients, intercept) in (("product", product), ("previous", PREVIOUS)):
        source, target = data.load("tr_reg_080"), Shape(big.vertices, big.faces)
        for shape in (source, target):
            shape.eigenbasis(100)
        cf.ANCHORS = anchors
        model = cf.ConfidenceModel(intercept, coefficients)
        out[label] = {}
        for key, p2p in (("first", first_map), ("again", earlier)):
            t = time.perf_counter()
            cf.map_confidence(source, target, p2p, None, model=model)
            out[label][key] = time.perf_counter() - t
        print(f"{label}: first {out[label]['first']:.2f} s, again {out[label]['again']:.2f} s", flush=True)
    cf.ANCHORS = product[0]
    from corrkit.rematch import PairSession

    source, target = data.load("tr_reg_080"), Shape(big.vertices, big.faces)
    for shape in (source, target):
        shape.eigenbasis(100)
    t = time.perf_counter()
    PairSession(source, target, threads=1).prepare_confidence()
    out["product"]["prepare"] = time.perf_counter() - t
    t = time.perf_counter()
    cf.map_confidence(source, target, first_map, None)
    out["product"]["after_prepare"] = time.perf_counter() - t
    print(f"product, session: prepare_confidence {out['product']['prepare']:.2f} s, then the first map's call "
          f"{out['product']['after_prepare']:.2f} s", flush=True)
    if json_out:
        Path(json_out).write_text(json.dumps(out, indent=1))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    f = sub.add_parser("features")
    f.add_argument("set")
    g = sub.add_parser("fit")
    g.add_argument("--times", default="0,0.0003,0.001,0.003,0.01")
    g.add_argument("--combos", default="distortion;residual;distortion,stretch;distortion,residual;"
                   "distortion_untrusted,residual;distortion,residual,stretch;distortion,residual,stretch,cycle;"
                   "distortion,residual,cycle,entropy,spread,descriptor;"
                   "distortion,residual,stretch,cycle,entropy,spread,descriptor,instability")
    g.add_argument("--json")
    e = sub.add_parser("evaluate")
    e.add_argument("set")
    e.add_argument("--json")
    e.add_argument("--previous", action="store_true", help="score the model before the fold-over signal")
    c = sub.add_parser("cost")
    c.add_argument("set")
    c.add_argument("--pairs", type=int, default=10)
    c.add_argument("--json")
    large = sub.add_parser("cost-large")
    large.add_argument("--size", type=int, default=50000)
    large.add_argument("--json")
    for p in (f, g, e, c, large):
        p.add_argument("--method", default="ifm")
        p.add_argument("--settings", default="auto,landmarks")
        p.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(args.threads)
    settings = [s for s in args.settings.split(",") if s]
    if args.command == "features":
        compute_features(args.set, args.method, settings)
    elif args.command == "fit":
        fit(args.method, settings, [float(t) for t in args.times.split(",")],
            [c.split(",") for c in args.combos.split(";")], args.json)
    elif args.command == "cost-large":
        cost_large(args.size, args.json)
    elif args.command == "cost":
        cost(args.set, args.method, args.pairs, args.json)
    else:
        evaluate(args.set, args.method, settings, args.json, args.previous)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
