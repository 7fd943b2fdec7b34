"""Fits of round 10's confidence variants on the 24 training pairs, left out by subject (see confidence_flex_study.py).

Every variant is a linear model of columns built from the cached smoothed log signals, fitted to
``log(err + 0.002)`` by least squares (non-negative weights on the monotone columns, free ones on
interactions and ranks) or by a pairwise logistic rank loss, and scored in sample and
leave-one-subject-out (subject = shape // 10; a cross-subject pair is held out in both its
subjects' folds and its two predictions averaged), pooled Spearman / per-pair Spearman / AUROC for
error > 0.05, on all pairs and on the 12 one-subject pairs (the kind the test set holds). The
ranking, not the calibration, is scored: a monotone logistic step after the fit changes no score.

    python benchmarks/confidence_flex_fit.py --json benchmarks/results/confidence_flex_train.json
    python benchmarks/confidence_flex_fit.py --only base,spline   # a subset of the variants
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_flex_study import flex_file  # noqa: E402
from confidence_fold_study import cached_training_pairs  # noqa: E402
from confidence_study import scores  # noqa: E402

BASE = ("distortion", "residual", "commute", "fold")
TIMES = (1e-3, 3e-3, 1e-2)
NEW = ("lapcomm", "res30", "res50", "hires30_100", "hires30_200", "hires50_100", "hires50_200", "ecc", "stretch",
       "dev_mean", "dev_rms", "dev_med", "dev_band", "cdev_mean", "lapmap", "xhires")
KNOTS = (0.1, 0.3, 0.5, 0.7, 0.9)  # quantiles of the training fold: knots of the monotone ramp splines


def load() -> list[dict]:
    """Per training pair: ``cols`` ``{name: (verts,)}`` of log smoothed signals, ``err``, ``subjects``."""
    from corrkit.confidence import _EPS, FOLD_THRESHOLD, smooth_signals

    data = []
    for spec, name, raw, pair, _maps in cached_training_pairs():
        T = pair.target
        with np.load(flex_file(name)) as d:
            new = {k: d[k] for k in d.files}
        verts = raw["verts"]
        cols: dict[str, np.ndarray] = {}
        for t in TIMES:
            sm = smooth_signals(T, {k: raw[k] for k in BASE}, t)
            sm["fold"] = np.maximum(sm["fold"] - FOLD_THRESHOLD, 0.0)
            for k, v in sm.items():
                cols[f"{k}@{t:g}"] = np.log(_EPS + v)[verts]
        sm = smooth_signals(T, {k: new[k] for k in NEW})
        for k, v in sm.items():
            cols[k] = np.log(_EPS + v)[verts]
        for t in (1e-3, 1e-2):
            cols[f"hires50_100@{t:g}"] = np.log(_EPS + smooth_signals(T, {"h": new["hires50_100"]}, t)["h"])[verts]
        for t in (1e-2, 3e-2):
            sm = smooth_signals(T, {k: raw[k] for k in ("area", "aniso")}, t)
            for k, v in sm.items():
                cols[f"{k}@{t:g}"] = np.log(_EPS + v)[verts]
        data.append({"name": name, "subjects": {spec[0] // 10, spec[1] // 10}, "cols": cols, "err": raw["err"]})
        print(f"# {name} loaded", file=sys.stderr, flush=True)
    return data


def _ranks(x: np.ndarray) -> np.ndarray:
    from scipy.stats import rankdata

    return rankdata(x) / len(x)


class Variant:
    """A linear model's columns: ``mono`` (weight >= 0), ``splines`` (monotone ramps), ``free`` (any sign)."""

    def __init__(self, label: str, mono=(), splines=(), inter=(), ranks=(), loss: str = "lsq", within: float = 0.5):
        self.label, self.mono, self.splines, self.inter, self.ranks = label, list(mono), list(splines), list(inter), \
            list(ranks)
        self.loss, self.within = loss, within
        self.calibrate = True
        self.n_pairs = 300_000  # vertex pairs of the rank loss (the product's refit takes more)

    def prepare(self, recs: list[dict]) -> None:
        """Statistics of the training fold: spline knots, interaction centres."""
        self.knots = {}
        for n in self.splines:
            x = np.concatenate([r["cols"][n] for r in recs])
            self.knots[n] = np.unique(np.quantile(x, KNOTS))
        self.centre = {n: float(np.mean(np.concatenate([r["cols"][n] for r in recs])))
                       for pair in self.inter for n in pair}

    def design(self, rec: dict) -> tuple[np.ndarray, int]:
        """``(X, m)``: the columns of one pair; the first ``m`` take non-negative weights."""
        c = rec["cols"]
        mono = [c[n] for n in self.mono]
        for n in self.splines:
            k = self.knots[n]
            x = c[n]
            # ramps that rise between consecutive knots (the outer two unbounded): each increasing, so
            # weights >= 0 make a monotone piecewise-linear spline; equal weights give x itself
            mono.append(np.minimum(x, k[0]))
            mono += [np.clip(x, k[i - 1], k[i]) - k[i - 1] for i in range(1, len(k))]
            mono.append(np.maximum(x - k[-1], 0.0))
        mono += [_ranks(c[n]) for n in self.ranks]
        free = [(c[a] - self.centre[a]) * (c[b] - self.centre[b]) for a, b in self.inter]
        cols = mono + free
        return np.stack(cols, 1), len(mono)

    def fit(self, recs: list[dict], rng: np.random.Generator) -> None:
        self.prepare(recs)
        parts = [self.design(r) for r in recs]
        m = parts[0][1]
        X = np.concatenate([p[0] for p in parts])
        y = np.concatenate([np.log(r["err"] + 0.002) for r in recs])
        if self.loss == "lsq":
            from scipy.optimize import lsq_linear

            A = np.hstack([np.ones((len(X), 1)), X])
            lb = np.r_[-np.inf, np.zeros(m), np.full(X.shape[1] - m, -np.inf)]
            self.w = lsq_linear(A, y, bounds=(lb, np.full(A.shape[1], np.inf))).x
        else:
            self.w = np.r_[0.0, rank_fit(parts, recs, rng, self.within, self.n_pairs)]
        # the product's calibration step: P(err <= 0.05) = sigmoid(a0 + a1 * prediction); the scores are of
        # -(a0 + a1 * prediction), so held-out pairs from different folds pool on the product's scale
        from confidence_study import BAD, fit_logistic

        pred = self.w[0] + X @ self.w[1:]
        a = fit_logistic(pred[:, None], (np.concatenate([r["err"] for r in recs]) <= BAD).astype(float))
        self.cal = (float(a[0]), float(a[1]))

    def predict(self, rec: dict) -> np.ndarray:
        X, _ = self.design(rec)
        if not self.calibrate:
            return self.w[0] + X @ self.w[1:]
        return -(self.cal[0] + self.cal[1] * (self.w[0] + X @ self.w[1:]))


def rank_fit(parts, recs, rng: np.random.Generator, within: float, n_pairs: int = 300_000,
             l2: float = 1e-3) -> np.ndarray:
    """Weights of a pairwise logistic rank loss: ``P(err_i > err_j) = sigmoid(w . (x_i - x_j))``.

    A share ``within`` of the vertex pairs are drawn inside one map (the ranking inside a pair), the
    rest from the pooled vertices (the pooled ranking); ties (errors within 10 %) are skipped.
    """
    from confidence_study import fit_logistic

    X = np.concatenate([p[0] for p in parts])
    e = np.concatenate([r["err"] for r in recs])
    offs = np.cumsum([0] + [len(r["err"]) for r in recs])
    nw = int(n_pairs * within)
    which = rng.integers(0, len(recs), nw)
    size = offs[which + 1] - offs[which]
    i_w = offs[which] + (rng.random(nw) * size).astype(int)
    j_w = offs[which] + (rng.random(nw) * size).astype(int)
    i_p = rng.integers(0, len(e), n_pairs - nw)
    j_p = rng.integers(0, len(e), n_pairs - nw)
    i, j = np.r_[i_w, i_p], np.r_[j_w, j_p]
    le = np.log(e + 0.002)
    keep = np.abs(le[i] - le[j]) > 0.1
    i, j = i[keep], j[keep]
    D = X[i] - X[j]
    lab = (e[i] > e[j]).astype(float)
    w = fit_logistic(D, lab, l2=l2)
    return w[1:]


def evaluate(data: list[dict], v: Variant, seed: int = 0) -> dict:
    """In-sample and left-out-by-subject scores of one variant."""
    rng = np.random.default_rng(seed)
    v.fit(data, rng)
    full_w = v.w.copy()
    res = {"label": v.label, "weights": [float(x) for x in full_w]}
    res["in"] = scores([(v.predict(r), r["err"]) for r in data])
    subjects = sorted(set().union(*(r["subjects"] for r in data)))
    preds: dict[int, list] = {i: [] for i in range(len(data))}
    for s in subjects:
        train = [r for r in data if s not in r["subjects"]]
        v.fit(train, rng)
        for i, r in enumerate(data):
            if s in r["subjects"]:
                preds[i].append(v.predict(r))
    oof = [np.mean(preds[i], axis=0) for i in range(len(data))]
    res["cv"] = scores([(u, r["err"]) for u, r in zip(oof, data, strict=True)])
    intra = [i for i, r in enumerate(data) if len(r["subjects"]) == 1]
    res["cv_intra"] = scores([(oof[i], data[i]["err"]) for i in intra])
    res["cv_pair"] = [float(spearman_pair(oof[i], data[i]["err"])) for i in range(len(data))]
    res["cv_subject_pooled"] = {}
    for s in subjects:
        idx = [i for i, r in enumerate(data) if s in r["subjects"]]
        res["cv_subject_pooled"][int(s)] = scores([(oof[i], data[i]["err"]) for i in idx])["spearman_pooled"]
    return res


def spearman_pair(u: np.ndarray, e: np.ndarray) -> float:
    from confidence_study import spearman

    return spearman(u, e)


def variants() -> dict[str, Variant]:
    """The variants of the study, by key."""
    at = lambda t: [f"{k}@{t:g}" for k in BASE]  # noqa: E731
    b = at(3e-3)
    pairs_ = [(b[i], b[j]) for i in range(4) for j in range(i + 1, 4)]
    out = {
        "base": Variant("the model's four signals (log-linear, least squares)", mono=b),
        "spline": Variant("monotone ramp splines of distortion, residual, commute (fold linear)", mono=b[3:],
                          splines=b[:3]),
        "scales": Variant("the four signals at 1e-3, 3e-3, 1e-2", mono=at(1e-3) + b + at(1e-2)),
        "spline_scales": Variant("splines of the three at three scales (fold linear)", mono=b[3:],
                                 splines=[f"{k}@{t:g}" for t in TIMES for k in BASE[:3]]),
        "inter": Variant("+ pairwise interactions (six)", mono=b, inter=pairs_),
        "spline_inter": Variant("splines + interactions", mono=b[3:], splines=b[:3], inter=pairs_),
        "ranks": Variant("+ within-pair ranks of the four (levels kept)", mono=b, ranks=b),
        "ranks_only3": Variant("+ within-pair ranks of distortion, residual, commute", mono=b, ranks=b[:3]),
        "rank_loss": Variant("the four, pairwise rank loss (half within pairs)", mono=b, loss="rank", within=0.5),
        "rank_loss_w": Variant("the four, pairwise rank loss (90 % within pairs)", mono=b, loss="rank", within=0.9),
        "rank_loss_p": Variant("the four, pairwise rank loss (pooled pairs only)", mono=b, loss="rank", within=0.0),
        "rank_loss_scales": Variant("three scales, rank loss (half within)", mono=at(1e-3) + b + at(1e-2),
                                    loss="rank", within=0.5),
    }
    h = "hires50_100"
    out.update({
        "spline_inter+hires": Variant("splines + interactions + hires50_100", mono=b[3:] + [h], splines=b[:3],
                                      inter=pairs_),
        "rank_w+hires": Variant("the four + hires50_100, rank loss (90 % within)", mono=b + [h], loss="rank",
                                within=0.9),
        "rank_w+spline_inter": Variant("splines + interactions, rank loss (90 % within)", mono=b[3:], splines=b[:3],
                                       inter=pairs_, loss="rank", within=0.9),
    })
    extra = NEW + ("area@0.01", "aniso@0.01")
    for n in extra:
        out[f"rank_w+{n}"] = Variant(f"the four + {n}, rank loss (90 % within)", mono=b + [n], loss="rank",
                                     within=0.9)
        if n != h:
            out[f"rank_w+hires+{n}"] = Variant(f"the four + hires50_100 + {n}, rank loss (90 % within)",
                                               mono=b + [h, n], loss="rank", within=0.9)
    out["rank_w+spline_inter+hires"] = Variant("splines + interactions + hires50_100, rank loss (90 % within)",
                                               mono=b[3:] + [h], splines=b[:3], inter=pairs_, loss="rank", within=0.9)
    out["rank_w+hires_all"] = Variant("the four + hires 30/100, 50/100, 50/200, rank loss (90 % within)",
                                      mono=b + ["hires30_100", h, "hires50_200"], loss="rank", within=0.9)
    out["rank_w+hires_scales"] = Variant("the four + hires50_100 at 1e-3, 3e-3, 1e-2, rank loss (90 % within)",
                                         mono=b + [f"{h}@0.001", h, f"{h}@0.01"], loss="rank", within=0.9)
    out["rank_w+hires_spline"] = Variant("the four + a monotone spline of hires50_100, rank loss (90 % within)",
                                         mono=b, splines=[h], loss="rank", within=0.9)
    out["rank_w+lapmap+xhires"] = Variant("the four + lapmap + xhires, rank loss (90 % within)",
                                          mono=b + ["lapmap", "xhires"], loss="rank", within=0.9)
    out["rank_w+hires+lapmap+xhires"] = Variant("the four + hires + lapmap + xhires, rank loss (90 % within)",
                                                mono=b + [h, "lapmap", "xhires"], loss="rank", within=0.9)
    out["lsq+lapmap+xhires"] = Variant("the four + lapmap + xhires, least squares", mono=b + ["lapmap", "xhires"])
    for w in (0.5, 0.7, 1.0):
        out[f"rank{w:g}+hires"] = Variant(f"the four + hires50_100, rank loss ({w:.0%} within)", mono=b + [h],
                                          loss="rank", within=w)
    for n in ("dev_mean", "dev_rms", "dev_med", "dev_band", "cdev_mean"):
        out[f"{n}_for_distortion"] = Variant(f"{n} instead of distortion", mono=[n] + b[1:])
    for n in NEW + ("area@0.01", "area@0.03", "aniso@0.01", "aniso@0.03"):
        out[f"+{n}"] = Variant(f"+ {n}", mono=b + [n])
    out["+ecc*stretch"] = Variant("+ ecc, stretch and their interaction", mono=b + ["ecc", "stretch"],
                                  inter=[("ecc", "stretch")])
    out["+ecc*distortion"] = Variant("+ ecc and its interaction with distortion", mono=b + ["ecc"],
                                     inter=[("ecc", b[0])])
    return out


def refit(data: list[dict], key: str, seed: int) -> str:
    """The product's :class:`corrkit.confidence.ConfidenceModel` of a variant of plain columns, fitted on all pairs."""
    v = variants()[key]
    if v.splines or v.inter or v.ranks:
        raise SystemExit(f"{key}: only plain log-signal columns map onto the product's model")
    v.n_pairs = 2_000_000  # the sampling noise of the weights (about 0.05 at 300k pairs) is then below 0.02
    v.fit(data, np.random.default_rng(seed))
    a0, a1 = v.cal
    names = {"hires50_100": "hires"}
    coefs = {names.get(n, n.split("@")[0]): round(float(a1 * w), 3) for n, w in zip(v.mono, v.w[1:], strict=True)}
    return f"ConfidenceModel({a0 + a1 * v.w[0]:.3f}, {coefs})"


def _fmt(s: dict) -> str:
    return f"{s['spearman_pooled']:.3f}/{s['spearman_pair']:.3f}/{s['auroc']:.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--only", help="comma-separated variant keys")
    ap.add_argument("--seed", type=int, default=0, help="of the rank loss's vertex pairs")
    ap.add_argument("--refit", help="print the product's model of this variant, fitted on all training pairs")
    ap.add_argument("--raw", action="store_true", help="score the log-error prediction, not the calibrated logit")
    args = ap.parse_args(argv)
    data = load()
    if args.refit:
        print(refit(data, args.refit, args.seed))
        return 0
    vs = variants()
    for v in vs.values():
        v.calibrate = not args.raw
    keys = args.only.split(",") if args.only else list(vs)
    print(f"{len(data)} training pairs; pooled / per pair / AUROC: in sample | left out by subject | "
          "left out, one-subject pairs | left-out pooled per held-out subject")
    results = []
    base_sub = None
    for key in keys:
        r = evaluate(data, vs[key], args.seed)
        r["key"] = key
        results.append(r)
        sub = r["cv_subject_pooled"]
        if key == "base":
            base_sub = sub
        wins = "" if base_sub is None else f" wins on {sum(sub[s] > base_sub[s] for s in sub)}/{len(sub)} subjects"
        print(f"{key:18s} in {_fmt(r['in'])} | cv {_fmt(r['cv'])} | intra {_fmt(r['cv_intra'])} |"
              f" subj {' '.join(f'{sub[s]:.3f}' for s in sorted(sub))}{wins}", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
