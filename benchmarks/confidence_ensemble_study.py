"""Training-only study of confidence signals from a second map and from the spectral embedding (issue 13).

The product's confidence (:mod:`corrkit.confidence`: distortion against 128 trusted anchors and the
residual against ``C``) finds the wrong vertices but ranks the small errors of the ~96 % right
ones weakly. This study tries three families not covered by ``confidence_signals_study.py``:

1. **Ensemble disagreement**: the distance on the source (sqrt(area) units; Euclidean ``_euc``
   or geodesic ``_geo``) between j's match under the full IFM map and under a second map of the
   same pair from the same initial map: the fast IFM* (500 samples, what ``corrkit.rematch.PairSession``
   shows first) ``disagree_star``, ZoomOut ``disagree_zoomout``, and the earliest stored state of
   the IFM run ``disagree_history`` (the product's ``instability`` over one state);
2. **Spectral resolution**: ``resolution_k``: ``1 / sigma_min`` of the Jacobian of the source's
   first ``k`` eigenfunctions (unit-area shape) at ``p2p[j]``, over the tangent plane: where every
   low eigenfunction is flat in some direction the pointwise step cannot pin the match along it;
   ``gn_step``: the Gauss-Newton displacement ``|J^+ r|`` that would bring ``Phi_M`` at the match
   to ``C``'s prediction ``r = Phi_N(j) C - Phi_M(p2p[j])`` (a positional error estimate; the
   residual divided by the resolution along the residual's direction);
3. **Cost margin** of the pointwise step in the embedding (``Phi_N C`` against ``Phi_M``): with
   ``c_i = |Phi_N(j) C - Phi_M(i)|^2``, ``margin_r = c(p2p[j]) / min_{|x_i - x_p2p[j]| > r} c_i``
   (near 1: a source vertex beyond ``r`` is as good a match), ``extent_d``: the mean distance from
   ``p2p[j]`` of the source vertices with ``c_i <= (1 + d) c(p2p[j])`` (the size of the
   near-optimal region, i.e. sliding), ``softspread``: the mean distance under the weights
   ``exp(-(c_i - c_min) / (0.2 c_min))``.

Every signal is smoothed like the product's (3e-3; also 1e-3 as ``name@0.001``), scored alone and
fitted next to the product's two with ``confidence_study.fit_model``; scores as in
``confidence_signals_study.py`` (pooled, per pair, AUROC, good-only, intra = the 12 one-subject
pairs). Needs the stored maps: ``correction_maps.py train --method ifm|ifm_star|zoomout --settings
auto`` and the product's signals ``confidence_study.py features train --settings auto``.

    python benchmarks/confidence_ensemble_study.py signals        # per-pair signals, cached beside the maps
    python benchmarks/confidence_ensemble_study.py fit > benchmarks/results/confidence_ensemble_train.log
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from confidence_signals_study import _good, _line  # noqa: E402
from confidence_study import feature_file, fit_model, scores  # noqa: E402
from correction_common import load_pair, pair_set  # noqa: E402
from correction_maps import load as load_maps  # noqa: E402
from correction_maps import store_dir  # noqa: E402

MARGIN_RADII = (0.03, 0.06, 0.12)
EXTENT_DELTAS = (0.1, 0.3, 1.0)
RESOLUTION_K = (20, 50, 100)
#: The second maps (``correction_maps.py`` methods): IFM* on three sample seeds and ZoomOut.
ENSEMBLE = ("ifm_star", "ifm_star_s1", "ifm_star_s2", "zoomout")
COMBOS = ["distortion,residual", "distortion,residual,disagree_star_euc", "distortion,residual,disagree_star_geo",
          "distortion,residual,disagree_zoomout_euc", "distortion,residual,disagree_history_euc",
          "distortion,residual,disagree_star_euc,disagree_zoomout_euc",
          "distortion,residual,resolution_20", "distortion,residual,resolution_50", "distortion,residual,resolution_100",
          "distortion,residual,gn_step", "distortion,residual,margin_0.03", "distortion,residual,margin_0.06",
          "distortion,residual,margin_0.12", "distortion,residual,extent_0.1", "distortion,residual,extent_0.3",
          "distortion,residual,extent_1", "distortion,residual,softspread",
          "distortion,residual,disagree_star_euc@0.001", "distortion,residual,disagree_star_euc,gn_step",
          "distortion,residual,disagree_star_euc,resolution_100,margin_0.06,extent_0.3",
          "distortion,residual,disagree_seeds", "distortion,residual,spread_seeds",
          "distortion,residual,disagree_seeds,spread_seeds",
          "commute", "residual,commute", "distortion,commute", "distortion,residual,commute",
          "distortion,residual,commute_15", "distortion,residual,commute_20", "distortion,residual,commute_40",
          "distortion,residual,commute_50", "distortion,residual,commute,margin_0.12",
          "distortion,residual,commute,disagree_star_euc"]
#: Other eigenpair counts of the commute-time distortion (the product's is corrkit.confidence.COMMUTE_K).
COMMUTE_VARIANTS = (15, 20, 40, 50)


def signal_file(pair: str) -> Path:
    return store_dir("ifm", "train") / f"{pair}__auto__ensemble.npz"


def vertex_jacobians(shape, k: int) -> np.ndarray:
    """``(n, 3, k)``: the area-weighted mean over the faces at each vertex of the gradients of ``Phi[:, :k]``.

    Unit-area shape (positions ``unit_vertices``, eigenbasis orthonormal for ``mass``), so lengths
    are in sqrt(area) units.
    """
    from corrkit.geometry import gradient_operator

    V, F = shape.unit_vertices, shape.faces
    G, fa = gradient_operator(V, F)
    _, phi = shape.eigenbasis(k)
    Jf = (G @ phi[:, :k]).reshape(len(F), 3, k) * fa[:, None, None]
    J = np.zeros((len(V), 3, k))
    w = np.zeros(len(V))
    for c in range(3):
        np.add.at(J, F[:, c], Jf)
        np.add.at(w, F[:, c], fa)
    return J / np.maximum(w, 1e-300)[:, None, None]


def spectral_signals(source, target, p2p: np.ndarray, C: np.ndarray) -> dict[str, np.ndarray]:
    """``resolution_k``, ``gn_step``, ``margin_r``, ``extent_d`` and ``softspread`` of the module docstring."""
    kN, kM = C.shape
    _, pM = source.eigenbasis(kM)
    _, pN = target.eigenbasis(kN)
    out: dict[str, np.ndarray] = {}
    J = None
    for k in RESOLUTION_K:
        J = vertex_jacobians(source, min(k, kM))
        ev = np.linalg.eigvalsh(np.einsum("nak,nbk->nab", J, J))  # ascending; [:, 0] ~ the normal direction
        out[f"resolution_{k}"] = 1.0 / np.sqrt(np.maximum(ev[:, 1], 1e-12))[p2p]
    # Gauss-Newton step at the match with the full-size Jacobian (the last one, k = kM)
    Jm = J[p2p]  # (n, 3, kM)
    r = pN[:, :kN] @ C - pM[p2p, :kM]
    A = np.einsum("nak,nbk->nab", Jm, Jm)
    w, U = np.linalg.eigh(A)
    inv = np.where(w > 1e-6 * w[:, -1:], 1.0 / np.maximum(w, 1e-300), 0.0)
    inv[:, 0] = 0.0  # the normal direction
    b = np.einsum("nak,nk->na", Jm, r)
    step = np.einsum("nab,nb,ncb->nc", U, inv * np.einsum("nab,na->nb", U, b), U)
    out["gn_step"] = np.linalg.norm(step, axis=1)
    X, Y = pN[:, :kN] @ C, pM[:, :kM]
    VS = source.unit_vertices
    y2 = (Y ** 2).sum(1)
    margins = {r_: np.empty(len(p2p)) for r_ in MARGIN_RADII}
    extents = {d: np.empty(len(p2p)) for d in EXTENT_DELTAS}
    soft = np.empty(len(p2p))
    for s in range(0, len(p2p), 400):
        sl = slice(s, min(s + 400, len(p2p)))
        cost = np.maximum((X[sl] ** 2).sum(1)[:, None] + y2[None] - 2 * X[sl] @ Y.T, 0.0)
        own = cost[np.arange(cost.shape[0]), p2p[sl]]
        dist = np.linalg.norm(VS[p2p[sl]][:, None] - VS[None], axis=2)
        for r_ in MARGIN_RADII:
            far = np.where(dist > r_, cost, np.inf).min(1)
            margins[r_][sl] = (own + 1e-9) / (far + 1e-9)
        for d in EXTENT_DELTAS:
            near = cost <= (1 + d) * own[:, None]
            extents[d][sl] = (dist * near).sum(1) / np.maximum(near.sum(1), 1)
        cmin = cost.min(1, keepdims=True)
        wgt = np.exp(-(cost - cmin) / (0.2 * cmin + 1e-12))
        soft[sl] = (wgt * dist).sum(1) / wgt.sum(1)
    out.update({f"margin_{r_:g}": v for r_, v in margins.items()})
    out.update({f"extent_{d:g}": v for d, v in extents.items()})
    out["softspread"] = soft
    return out


def disagreement(pair, p2p: np.ndarray, other: np.ndarray, name: str) -> dict[str, np.ndarray]:
    """Euclidean and geodesic distance on the source (sqrt(area) units) between two maps' matches."""
    S = pair.source
    euc = np.linalg.norm(S.unit_vertices[p2p] - S.unit_vertices[other], axis=1)
    geo = pair.D[p2p, other] / np.sqrt(S.area)
    return {f"disagree_{name}_euc": euc, f"disagree_{name}_geo": geo}


def ensemble_signals(pair, p2p: np.ndarray, history: np.ndarray) -> dict[str, np.ndarray]:
    """The disagreement signals of one training pair's IFM map ``p2p`` with the other stored maps."""
    name = pair.name
    out = disagreement(pair, p2p, history[0], "history")
    stars = []
    for other in ENSEMBLE:
        m2 = load_maps(other, "train", name, "auto")
        if m2 is None:
            continue
        if other in ("ifm_star", "zoomout"):
            out.update(disagreement(pair, p2p, m2["p2p"], other.replace("ifm_", "")))
        if other.startswith("ifm_star"):
            stars.append(m2["p2p"])
    if len(stars) > 1:
        V = pair.source.unit_vertices
        P = np.stack([V[q] for q in stars])  # (s, n, 3)
        out["disagree_seeds"] = np.linalg.norm(P - V[p2p][None], axis=2).mean(0)
        out["spread_seeds"] = np.linalg.norm(P - P.mean(0)[None], axis=2).mean(0)
    return out


def compute_signals() -> None:
    """The spectral signals of every training pair's automatic-setting IFM map, cached beside the maps."""
    import time

    for spec in pair_set("train"):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        out = signal_file(name)
        maps = load_maps("ifm", "train", name, "auto")
        if maps is None or out.exists():
            continue
        t = time.perf_counter()
        p = load_pair(spec)
        np.savez(out, **spectral_signals(p.source, p.target, maps["p2p"], maps["C"]))
        print(f"{name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)


def fit() -> int:
    """Single-signal scores and fits next to the product's two signals (see the module docstring)."""
    from corrkit.confidence import _EPS, ANCHORS, commute_signal, smooth_signals, target_anchors

    intra = set(pair_set("train_intra"))
    data = []
    for spec in pair_set("train"):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        path, base = signal_file(name), feature_file("ifm", "train", name, "auto")
        if not path.exists() or not base.exists():
            continue
        p = load_pair(spec)
        with np.load(path) as d, np.load(base) as b:
            raw = {k: d[k] for k in d.files}
            raw.update(distortion=b["distortion"], residual=b["residual"])
            verts, err = b["verts"], b["err"]
        maps = load_maps("ifm", "train", name, "auto")
        raw.update(ensemble_signals(p, maps["p2p"], maps["history"]))
        raw["commute"] = commute_signal(p.source, p.target, maps["p2p"], target_anchors(p.target, ANCHORS))
        for k in COMMUTE_VARIANTS:
            raw[f"commute_{k}"] = commute_signal(p.source, p.target, maps["p2p"], target_anchors(p.target, ANCHORS), k)
        sm = smooth_signals(p.target, raw, 3e-3)
        sm.update({f"{k}@0.001": v for k, v in smooth_signals(p.target, raw, 1e-3).items()})
        data.append((spec in intra, {k: v[verts] for k, v in sm.items()}, err))
    print(f"{len(data)} training maps (automatic setting, IFM), smoothing 3e-3 (@0.001: 1e-3); "
          "fits: all pairs, then the same fit on the one-subject pairs (intra)")
    for name in sorted(data[0][1]):
        recs = [(f[name], e) for _, f, e in data]
        print(_line(name, scores(recs), _good(recs)), flush=True)
    for combo in COMBOS:
        names = combo.split(",")
        X = [np.stack([np.log(_EPS + f[n]) for n in names], 1) for _, f, _ in data]
        c0, c = fit_model(np.concatenate(X), np.concatenate([e for *_, e in data]))
        recs = [(-(c0 + x @ c), e) for x, (_, _, e) in zip(X, data, strict=True)]
        si = scores([r for r, (is_intra, *_) in zip(recs, data, strict=True) if is_intra])
        print(_line("fit " + "+".join(names), scores(recs), _good(recs),
                    f" | intra {si['spearman_pooled']:.3f}/{si['spearman_pair']:.3f}/{si['auroc']:.3f}"
                    f"  c0={c0:.3f} c={np.round(c, 3).tolist()}"), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    command = (argv if argv is not None else sys.argv[1:] or ["fit"])[0]
    if command == "signals":
        compute_signals()
        return 0
    return fit()


if __name__ == "__main__":
    raise SystemExit(main())
