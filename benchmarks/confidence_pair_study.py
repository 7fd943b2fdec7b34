"""Training-only study: pair-level features added to the per-vertex confidence model, cross-validated by subject.

Every signal of the product's confidence (:mod:`corrkit.confidence`) is relative within the pair,
so a map that is wrong everywhere but locally smooth (the failed training pair 006 -> 079, error
541) still shows its torso as reliable. This study adds to the product's four per-vertex terms a
few **pair-level** features, one value for all vertices of a pair (so they shift a pair's level in
the pooled ranking and leave the ranking inside a pair as the fit's per-vertex weights make it):

- ``med:<s>``, ``mean:<s>``, ``q90:<s>``: the median, mean and 90th percentile over the target's
  vertices of ``log(eps + smoothed s)`` for s = distortion, residual, commute (the model's inputs);
- ``foldfrac``: ``log(0.01 + share of vertices whose smoothed fold exceeds 0.5)``;
- ``ortho``: ``log`` of ``|C^T C - I|_F / sqrt(k)`` of the functional map fitted to ``p2p`` at
  ``k = 30`` (a near-isometric map has a near-orthogonal ``C``);
- ``uncovered``: ``log(0.01 + share of the source's area that no target vertex maps to)``.

(The automatic search's winner score and margin are not stored with the maps of
``benchmarks/correction_maps.py``, so they are not tried.) Each variant is fitted with
``confidence_fold_study.evaluate_variant``'s machinery (``confidence_study.fit_model``: least
squares of ``log(err + 0.002)`` with non-negative weights, then a logistic calibration), in sample
and leave-one-subject-out, on the 24 training pairs and their stored IFM maps and signals
(``confidence_fold_study.py features``).

    python benchmarks/confidence_pair_study.py fit --json benchmarks/results/confidence_pair_train.json
    python benchmarks/confidence_pair_study.py grid --json benchmarks/results/confidence_pair_grid_train.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_fold_study import _fmt, cached_training_pairs, fit_target  # noqa: E402
from confidence_study import scores  # noqa: E402

VERTEX = ("distortion", "residual", "commute", "fold")
LOGGED = ("distortion", "residual", "commute")
FAILED = "006-079"
#: The grid of pair-feature weights of ``grid``.
WEIGHTS = np.linspace(0.0, 4.0, 41)


def pair_features(source, target, p2p: np.ndarray, inputs: dict[str, np.ndarray], logs: dict[str, np.ndarray],
                  k: int = 30) -> dict[str, float]:
    """The pair-level features of the module docstring from the model's smoothed ``inputs`` and their ``logs``."""
    from corrkit.maps import p2p_to_fmap

    out: dict[str, float] = {}
    for s in LOGGED:
        v = logs[s]
        out[f"med:{s}"] = float(np.median(v))
        out[f"mean:{s}"] = float(np.mean(v))
        out[f"q90:{s}"] = float(np.quantile(v, 0.9))
    out["foldfrac"] = float(np.log(0.01 + np.mean(inputs["fold"] > 0.0)))  # inputs' fold is already beyond 0.5
    k = min(k, source.n_vertices, target.n_vertices)
    C = p2p_to_fmap(p2p, source.eigenbasis(k)[1], target.eigenbasis(k)[1], target.mass)
    out["ortho"] = float(np.log(np.linalg.norm(C.T @ C - np.eye(C.shape[1])) / np.sqrt(C.shape[1])))
    hit = np.zeros(source.n_vertices, bool)
    hit[p2p] = True
    out["uncovered"] = float(np.log(0.01 + source.mass[~hit].sum() / source.mass.sum()))
    return out


def load_all() -> list[dict]:
    """Per training pair: the model's log inputs at its error vertices, its pair features and errors."""
    from corrkit.confidence import _EPS, model_inputs

    data = []
    for spec, name, raw, pair, maps in cached_training_pairs():
        inputs = model_inputs(pair.target, {k: raw[k] for k in VERTEX})
        logs = {k: np.log(_EPS + v) for k, v in inputs.items()}
        pf = pair_features(pair.source, pair.target, maps["p2p"], inputs, logs)
        data.append({"spec": spec, "name": name, "subjects": {spec[0] // 10, spec[1] // 10}, "logs": logs,
                     "pair": pf, "verts": raw["verts"], "err": raw["err"], "mean_error": float(raw["err"].mean())})
        print(f"# {name} loaded: error {1e3 * raw['err'].mean():.1f}, "
              + " ".join(f"{k}={v:.2f}" for k, v in pf.items()), file=sys.stderr, flush=True)
    return data


def design(rec: dict, vertex: list[str], pair: list[str]) -> np.ndarray:
    """Columns: the per-vertex logs at the error vertices, then the pair features (constant within the pair)."""
    v = rec["verts"]
    cols = [rec["logs"][n][v] for n in vertex] + [np.full(len(v), rec["pair"][n]) for n in pair]
    return np.stack(cols, 1)


def evaluate(data: list[dict], label: str, vertex: list[str], pair: list[str]) -> dict:
    """In-sample and leave-one-subject-out scores, and the failed pair's mean confidence, of one variant."""

    def fit(recs):
        X = np.concatenate([design(r, vertex, pair) for r in recs])
        return fit_target(X, np.concatenate([r["err"] for r in recs]), "log:0.002")

    def z(model, rec):
        c0, c = model
        return c0 + design(rec, vertex, pair) @ c  # confidence = sigmoid(z)

    full = fit(data)
    subjects = sorted(set().union(*(r["subjects"] for r in data)))
    folds = {s: fit([r for r in data if s not in r["subjects"]]) for s in subjects}
    zin = [z(full, r) for r in data]
    zcv = [np.mean([z(folds[s], r) for s in r["subjects"]], axis=0) for r in data]
    res = {"label": label, "vertex": vertex, "pair": pair, "intercept": full[0],
           "coefficients": [float(x) for x in full[1]]}
    intra = [i for i, r in enumerate(data) if len(r["subjects"]) == 1]
    for tag, zs in (("in", zin), ("cv", zcv)):
        res[tag] = scores([(-u, r["err"]) for r, u in zip(data, zs, strict=True)])
        res[f"{tag}_intra"] = scores([(-zs[i], data[i]["err"]) for i in intra])
        conf = {r["name"]: float(np.mean(1 / (1 + np.exp(-np.clip(u, -50, 50))))) for r, u in zip(data, zs,
                                                                                                    strict=True)}
        res[f"{tag}_mean_conf"] = conf
    return res


def fit_all(json_out: str | None) -> None:
    """The model's four terms, then with each pair feature and a few small groups of them."""
    data = load_all()
    base = list(VERTEX)
    names = list(data[0]["pair"])
    print("pair features against the pair's mean error (Spearman over the 24 pairs):")
    from scipy.stats import spearmanr

    me = [r["mean_error"] for r in data]
    for n in names:
        print(f"  {n:18s} {spearmanr([r['pair'][n] for r in data], me)[0]:+.3f}  failed pair "
              f"{data[[r['name'] for r in data].index(FAILED)]['pair'][n]:.2f}, others median "
              f"{np.median([r['pair'][n] for r in data if r['name'] != FAILED]):.2f}")
    runs = [("the model (distortion, residual, commute, fold beyond 0.5)", base, [])]
    runs += [(f"+ {n}", base, [n]) for n in names]
    runs += [("+ the three medians", base, [f"med:{s}" for s in LOGGED]),
             ("+ the three means", base, [f"mean:{s}" for s in LOGGED]),
             ("+ the three 90th percentiles", base, [f"q90:{s}" for s in LOGGED]),
             ("+ foldfrac, ortho, uncovered", base, ["foldfrac", "ortho", "uncovered"]),
             ("+ med:distortion, foldfrac, ortho", base, ["med:distortion", "foldfrac", "ortho"]),
             ("+ all pair features", base, names)]
    print(f"{len(data)} training maps; pooled / per pair / AUROC: in sample | left out by subject | left out, "
          f"one-subject pairs; mean confidence of {FAILED} in sample / left out")
    results = []
    for label, vertex, pair in runs:
        r = evaluate(data, label, vertex, pair)
        results.append(r)
        print(f"{label:60s} in {_fmt(r['in'])} | cv {_fmt(r['cv'])} | cv intra {_fmt(r['cv_intra'])} | "
              f"{FAILED} {r['in_mean_conf'][FAILED]:.2f}/{r['cv_mean_conf'][FAILED]:.2f} | c0={r['intercept']:.3f} "
              f"c={np.round(r['coefficients'], 3).tolist()}", flush=True)
    if json_out:
        Path(json_out).write_text(json.dumps(results, indent=1))


def _pooled(data: list[dict], zs: list[np.ndarray]) -> dict:
    return scores([(-u, r["err"]) for r, u in zip(data, zs, strict=True)])


def grid_all(json_out: str | None, weights: np.ndarray = WEIGHTS) -> None:
    """The product's model with one pair-level offset ``- w * feature``, ``w`` chosen to maximise the pooled Spearman.

    The least-squares fit of ``fit`` weighs the failed pair's errors by their log, not by the
    ranks the score counts; here the per-vertex model stays :data:`corrkit.confidence.MODEL` and
    only the weight of one pair feature (or of two, on a coarse grid) is chosen, in sample and
    leave-one-subject-out (each fold picks ``w`` on the pairs without that subject and scores the
    held-out pairs; a pair held out twice gets the mean of its two predictions).
    """
    from corrkit.confidence import MODEL

    data = load_all()
    base = [MODEL.intercept + sum(c * r["logs"][n][r["verts"]] for n, c in MODEL.coefficients.items())
            for r in data]
    names = list(data[0]["pair"])
    combos = [(n,) for n in names] + [("med:distortion", "foldfrac"), ("q90:residual", "foldfrac"),
                                      ("mean:distortion", "foldfrac")]
    subjects = sorted(set().union(*(r["subjects"] for r in data)))
    b0 = _pooled(data, base)
    print(f"{len(data)} training maps; the model: pooled/per pair/AUROC {_fmt(b0)}; {FAILED} mean confidence "
          f"{np.mean(1 / (1 + np.exp(-base[[r['name'] for r in data].index(FAILED)]))):.2f}")
    results = [{"label": "the model", "in": b0, "cv": b0}]
    iF = [r["name"] for r in data].index(FAILED)
    for combo in combos:
        grid = [(w,) for w in weights] if len(combo) == 1 else [(a, b) for a in weights[::4] for b in weights[::4]]
        F = np.array([[r["pair"][n] for n in combo] for r in data])
        F -= np.median(F, axis=0)  # a pair of median level keeps its confidence

        def zs(w, idx, F=F):
            return [base[i] - F[i] @ np.asarray(w) for i in idx]

        def best(idx, grid=grid, zs=zs):
            sub = [data[i] for i in idx]
            return max(grid, key=lambda wt: _pooled(sub, zs(wt, idx))["spearman_pooled"])

        w_in = best(range(len(data)))
        zin = zs(w_in, range(len(data)))
        wf = {s: best([i for i, r in enumerate(data) if s not in r["subjects"]]) for s in subjects}
        zcv = [np.mean([base[i] - F[i] @ np.asarray(wf[s]) for s in r["subjects"]], axis=0)
               for i, r in enumerate(data)]
        rin, rcv = _pooled(data, zin), _pooled(data, zcv)
        intra = [i for i, r in enumerate(data) if len(r["subjects"]) == 1]
        rci = _pooled([data[i] for i in intra], [zcv[i] for i in intra])
        conf = float(np.mean(1 / (1 + np.exp(-np.clip(zcv[iF], -50, 50)))))
        results.append({"label": "+ " + ", ".join(combo), "w_in": list(map(float, w_in)),
                        "w_folds": {str(s): list(map(float, w)) for s, w in wf.items()}, "in": rin, "cv": rcv,
                        "cv_intra": rci, "failed_mean_conf_cv": conf})
        print(f"+ {', '.join(combo):32s} w={np.round(w_in, 2).tolist()} in {_fmt(rin)} | cv {_fmt(rcv)} | "
              f"cv intra {_fmt(rci)} | {FAILED} left out {conf:.2f} | fold w "
              + " ".join(f"{np.round(w, 1).tolist()}" for w in wf.values()), flush=True)
    if json_out:
        Path(json_out).write_text(json.dumps(results, indent=1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=["fit", "grid"])
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    if args.command == "fit":
        fit_all(args.json)
    else:
        grid_all(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
