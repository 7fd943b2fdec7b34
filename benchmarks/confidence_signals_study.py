"""Training-only study of candidate confidence signals beyond the product's (corrkit.confidence).

The question (issue 13, item 2): the product's confidence finds the wrong vertices, but among the
~96 % right ones (errors 0.005-0.03 sqrt(area)) it ranks the errors poorly. This study computes,
for every training pair's stored automatic-setting IFM map (``benchmarks/correction_maps.py
train``), candidate signals that might resolve those errors, scores each alone (smoothed at the
product's time 3e-3) and fits the product's logistic model (``confidence_study.fit_model``) to
combinations, on all 24 training pairs, and reports the same fit on the 12 one-subject pairs
(``intra``, like the faust45 test set). Scores: Spearman of the uncertainty with the true
per-vertex error, pooled over vertices and the mean per pair, the AUROC for error > 0.05, and the
pooled Spearman among the right vertices only (error <= 0.05, ``good``).

Signals (all lengths in sqrt(area) units of their shape):

- ``distortion64/128/256``: the product's distortion signal at 64, 128 or 256 anchors;
- ``residual``: the product's residual ``|Phi_N(j) C - Phi_M(p2p[j])| / |Phi_M(p2p[j])|``;
- ``residual_nn``: the distance from ``Phi_N(j) C`` to the nearest source embedding row (over |Phi_M(p2p[j])|);
- ``ring``: mean ``|log((d_M + 0.003) / (d_N + 0.003))|`` over j's 16 nearest target neighbours and
  their images (a fine-scale metric distortion with many anchors near j);
- ``density``: ``|log(target area mapped onto p2p[j] / its area)|`` (many-to-one or holes);
- ``relocation``: how far the source vertex near ``p2p[j]`` (48 nearest) that best keeps j's
  distances to the trusted anchors (weights ``1/(0.05 + d_N)``) lies from ``p2p[j]``;
- ``flatness``: ``1 / mean |WKS(i) - WKS(j)| / |x_i - x_j|`` over j's 64 nearest target neighbours
  (a flat descriptor landscape leaves the position along it ambiguous);
- ``edge``: the mean edge length at ``p2p[j]`` (the resolution floor of a vertex-to-vertex map);
- ``centrality``: ``median / mean geodesic distance to the anchors`` (large in the middle of the shape);
- ``hks``: ``median / HKS(t = 0.01)`` (small HKS: flat, central regions);
- ``oracle_true_error`` (not a signal: it uses the ground truth): the true error smoothed like the
  signals, an upper bound for what a smooth signal can reach.

Also: the model's two signals at several smoothing times at once (``MULTISCALE``) and the ratio of
their two coefficients (``RATIOS``; only the ratio matters to the rank scores).

    python benchmarks/confidence_signals_study.py > benchmarks/results/confidence_signals_train.log
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_study import BAD, fit_model, scores, spearman  # noqa: E402
from correction_common import load_pair, pair_set  # noqa: E402
from correction_maps import load as load_maps  # noqa: E402

COMBOS = ["distortion64", "distortion64,stretch", "distortion128", "distortion256", "residual",
          "distortion128,residual", "distortion64,residual", "distortion256,residual", "distortion128,residual,stretch",
          "distortion128,residual_nn", "distortion128,residual,flatness", "distortion128,residual,edge",
          "distortion128,residual,ring", "distortion128,residual,density", "distortion128,residual,relocation",
          "distortion128,residual,centrality", "distortion128,residual,hks",
          "distortion128,residual,stretch,flatness,edge,ring,density"]


#: Other smoothing times of the model's two signals, fitted next to 3e-3 (multi-scale variants).
SCALES = (3e-4, 1e-2)
MULTISCALE = ["distortion128,residual,distortion128@0.0003,residual@0.0003",
              "distortion128,residual,distortion128@0.01,residual@0.01",
              "distortion128,residual,distortion128@0.0003,residual@0.0003,distortion128@0.01,residual@0.01"]
#: Ratios residual / distortion of the two coefficients (the fit's ratio is 0.63).
RATIOS = (0.3, 0.5, 0.625, 1.0, 2.0, 3.0)


def _distortion(source, target, p2p, count: int):
    """The product's trusted-anchor distortion at ``count`` anchors, and the kept anchors' rows."""
    from corrkit.confidence import DISTORTION_OFFSET, TRUST_FACTOR, TRUST_MIN, target_anchors
    from corrkit.constraints import landmark_distances

    anchors = target_anchors(target, count)
    dN = landmark_distances(target, anchors) / np.sqrt(target.area)
    dM = landmark_distances(source, p2p[anchors]) / np.sqrt(source.area)
    rel = np.abs(dN - dM[:, p2p]) / (DISTORTION_OFFSET + dN)
    own = np.median(rel[:, anchors], axis=0)
    keep = own <= max(TRUST_FACTOR * np.median(own), TRUST_MIN)
    return rel[keep].max(0), dN, dM, keep


def signals(pair, maps) -> dict[str, np.ndarray]:
    """Every candidate signal of the module docstring for one stored map, ``{name: (n,)}``."""
    from scipy.spatial import cKDTree

    from corrkit.confidence import residual_signal, stretch_signal
    from corrkit.descriptors import normalize_columns, wks
    from corrkit.geometry import edges

    S, T, p2p, C = pair.source, pair.target, maps["p2p"], maps["C"]
    out = {"stretch": stretch_signal(S, T, p2p), "residual": residual_signal(S, T, p2p, C)}
    for count in (64, 256, 128):  # 128 last: its rows feed the relocation signal
        out[f"distortion{count}"], dN, dM, keep = _distortion(S, T, p2p, count)
    _, pM = S.eigenbasis(C.shape[1])
    _, pN = T.eigenbasis(C.shape[0])
    out["residual_nn"] = cKDTree(pM).query(pN @ C)[0] / np.linalg.norm(pM[p2p], axis=1)
    VS, VT = S.vertices / np.sqrt(S.area), T.vertices / np.sqrt(T.area)
    dk, ik = cKDTree(VT).query(VT, 65)
    dk, ik = dk[:, 1:], ik[:, 1:]
    dm = np.linalg.norm(VS[p2p[ik[:, :16]]] - VS[p2p][:, None], axis=2)
    out["ring"] = np.abs(np.log((dm + 0.003) / (dk[:, :16] + 0.003))).mean(1)
    got = np.bincount(p2p, T.mass / T.mass.sum(), minlength=S.n_vertices)
    out["density"] = np.abs(np.log((got[p2p] + 1e-6) / (S.mass / S.mass.sum())[p2p]))
    # relocation: the candidate source vertex that best keeps the distances to the trusted anchors
    dNk, dMk = dN[keep], dM[keep]
    w = 1.0 / (0.05 + dNk)
    cand = cKDTree(VS).query(VS[p2p], 48)[1]
    best = np.empty(T.n_vertices)
    for s in range(0, T.n_vertices, 500):
        sl = slice(s, min(s + 500, T.n_vertices))
        r = (np.abs(dMk[:, cand[sl]] - dNk[:, sl, None]) * w[:, sl, None]).sum(0)
        y = cand[sl][np.arange(r.shape[0]), r.argmin(1)]
        best[sl] = np.linalg.norm(VS[y] - VS[p2p[sl]], axis=1)
    out["relocation"] = best
    ev, phi = T.eigenbasis(100)
    W = normalize_columns(wks(ev, phi, 50), T.mass)
    out["flatness"] = 1.0 / (np.linalg.norm(W[ik] - W[:, None], axis=2) / np.maximum(dk, 1e-9)).mean(1)
    E = edges(S.faces)
    length = np.linalg.norm(VS[E[:, 0]] - VS[E[:, 1]], axis=1)
    total = np.bincount(E[:, 0], length, S.n_vertices) + np.bincount(E[:, 1], length, S.n_vertices)
    count = np.bincount(E[:, 0], None, S.n_vertices) + np.bincount(E[:, 1], None, S.n_vertices)
    out["edge"] = (total / np.maximum(count, 1))[p2p]
    ecc = dN.mean(0)
    out["centrality"] = np.median(ecc) / ecc
    h = (phi ** 2 * np.exp(-ev * 0.01)).sum(1)
    out["hks"] = np.median(h) / h
    return out


def _line(name: str, sc: dict, good: float, extra: str = "") -> str:
    return (f"{name:58s} pooled {sc['spearman_pooled']:+.3f} per pair {sc['spearman_pair']:+.3f} "
            f"AUROC {sc['auroc']:.3f} good {good:+.3f}{extra}")


def _good(recs) -> float:
    U = np.concatenate([u[e <= BAD] for u, e in recs])
    E = np.concatenate([e[e <= BAD] for _, e in recs])
    return spearman(U, E)


def main() -> int:
    from corrkit.confidence import _EPS, smooth_signals
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    intra = set(pair_set("train_intra"))
    data = []
    for spec in pair_set("train"):
        maps = load_maps("ifm", "train", f"{spec[0]:03d}-{spec[1]:03d}", "auto")
        if maps is None:
            continue
        p = load_pair(spec)
        verts, err = p.vertex_errors(maps["p2p"])
        raw = signals(p, maps)
        # the oracle: the TRUE error smoothed like the signals (how far any smooth signal could go)
        truth, has = np.zeros(p.target.n_vertices), np.zeros(p.target.n_vertices)
        truth[verts], has[verts] = err, 1.0
        raw.update({"oracle_true_error": truth, "_has": has})
        sm = smooth_signals(p.target, raw, 3e-3)
        sm["oracle_true_error"] = sm["oracle_true_error"] / np.maximum(sm.pop("_has"), 1e-12)
        # the model's two signals at other smoothing times, for the multi-scale fits
        product = {"distortion128": raw["distortion128"], "residual": raw["residual"]}
        for t in SCALES:
            sm.update({f"{k}@{t:g}": v for k, v in smooth_signals(p.target, product, t).items()})
        data.append((spec in intra, {k: v[verts] for k, v in sm.items()}, err))
        print(f"# {p.name} done", file=sys.stderr, flush=True)
    print(f"{len(data)} training maps (automatic setting, IFM), smoothing 3e-3; "
          "fits: all pairs, then the same fit on the one-subject pairs (intra)")
    for name in [n for n in data[0][1] if "@" not in n]:
        recs = [(f[name], e) for _, f, e in data]
        print(_line(name, scores(recs), _good(recs)))
    for combo in COMBOS + MULTISCALE:
        names = combo.split(",")
        X = [np.stack([np.log(_EPS + f[n]) for n in names], 1) for _, f, _ in data]
        c0, c = fit_model(np.concatenate(X), np.concatenate([e for *_, e in data]))
        recs = [(-(c0 + x @ c), e) for x, (_, _, e) in zip(X, data, strict=True)]
        sub = [r for r, (is_intra, *_) in zip(recs, data, strict=True) if is_intra]
        si = scores(sub)
        print(_line("fit " + "+".join(names), scores(recs), _good(recs),
                    f" | intra {si['spearman_pooled']:.3f}/{si['spearman_pair']:.3f}/{si['auroc']:.3f}"
                    f"  c0={c0:.3f} c={np.round(c, 3).tolist()}"), flush=True)
    for ratio in RATIOS:  # Spearman and AUROC depend only on the ratio of the two coefficients
        recs = [(np.log(_EPS + f["distortion128"]) + ratio * np.log(_EPS + f["residual"]), e) for _, f, e in data]
        sub = [r for r, (is_intra, *_) in zip(recs, data, strict=True) if is_intra]
        si = scores(sub)
        print(_line(f"distortion128 + {ratio:g} x residual (log)", scores(recs), _good(recs),
                    f" | intra {si['spearman_pooled']:.3f}/{si['spearman_pair']:.3f}/{si['auroc']:.3f}"), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
