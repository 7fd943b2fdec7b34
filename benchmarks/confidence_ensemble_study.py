"""Training-only study of confidence signals from a second map, the spectral embedding and commute times (issue 13).

The product's confidence (:mod:`corrkit.confidence`: distortion against 128 trusted anchors and the
residual against ``C``) finds the wrong vertices but ranks the small errors of the ~96 % right
ones weakly. This study tries families not covered by ``confidence_signals_study.py``:

1. **Ensemble disagreement**: the distance on the source (sqrt(area) units; Euclidean ``_euc``
   or geodesic ``_geo``) between j's match under the full IFM map and under a second map of the
   same pair from the same initial map: the fast IFM* (500 samples, what ``corrkit.rematch.PairSession``
   shows first) ``disagree_star``, ZoomOut ``disagree_zoomout``, the earliest stored state of
   the IFM run ``disagree_history`` (the product's ``instability`` over one state), and IFM* on
   three sample seeds (``disagree_seeds``: mean distance to the IFM match; ``spread_seeds``: the
   three matches' mean distance to their centroid);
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
   ``exp(-(c_i - c_min) / (0.2 c_min))``;
4. **Maps at several k** from the same ``C`` (``nn_k``: the nearest neighbour of ``Phi_N(j) C[:k, :k]``
   against ``p2p[j]``; ``nn_spread``), and **map-level** signals in ``grid`` (a smoothed signal's
   median, mean or 90th percentile over the pair, one value for all its vertices, for the pooled rank);
5. **Commute-time distortion** ``commute`` (:func:`corrkit.confidence.commute_signal`): the product's
   distortion form with the truncated commute-time distance instead of the geodesic one, and in
   ``grid`` its variants ``phi_i / lambda_i^(p/2)`` (p = 2: biharmonic) at several k and offsets.

Every signal is smoothed like the product's (3e-3; also 1e-3 as ``name@0.001``), scored alone and
fitted next to the product's two with ``confidence_study.fit_model``; scores as in
``confidence_signals_study.py`` (pooled, per pair, AUROC, good-only, intra = the 12 one-subject
pairs). Needs the stored maps: ``correction_maps.py train --method ifm|ifm_star|zoomout --settings
auto`` and the product's signals ``confidence_study.py features train --settings auto``.

    python benchmarks/confidence_ensemble_study.py signals        # per-pair signals, cached beside the maps
    python benchmarks/confidence_ensemble_study.py fit > benchmarks/results/confidence_ensemble_train.log
    python benchmarks/confidence_ensemble_study.py grid > benchmarks/results/confidence_ensemble_grid_train.log

The ``commute`` signal (:func:`corrkit.confidence.commute_signal`) won and joined the product's model
with the coefficients of the ``fit distortion+residual+commute`` line; ``grid`` holds the variants
it was chosen from (eigenpairs, the power of the eigenvalue weights, the offset).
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
          "distortion,residual,resolution_20", "distortion,residual,resolution_50",
          "distortion,residual,resolution_100",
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
          "distortion,residual,commute,disagree_star_euc",
          "distortion,residual,nn_20", "distortion,residual,nn_50", "distortion,residual,nn_100",
          "distortion,residual,nn_spread"]
#: Other eigenpair counts of the commute-time distortion (the product's is corrkit.confidence.COMMUTE_K).
COMMUTE_VARIANTS = (15, 20, 40, 50)
#: Sizes of the maps at several k (``multik_signals``).
MULTI_K = (20, 35, 50, 75, 100)
#: Signals also scored at smoothing time 1e-3.
AT_1E3 = ("disagree_star_euc", "margin_0.12", "commute")
#: ``grid``: spectral distortion variants ``(k, power, offset)`` and the extras of the weight grid.
GRID = [(k, pw, o) for k in (10, 15, 20, 30, 40, 50, 70) for pw in (0.5, 1, 2) for o in (0.05, 0.1, 0.2)]
WEIGHT_GRID = ("disagree_star_euc", "disagree_zoomout_euc", "margin_0.12", "extent_1", "softspread", "resolution_20")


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


def multik_signals(pair, p2p: np.ndarray, C: np.ndarray) -> dict[str, np.ndarray]:
    """``nn_k``: distance on the source between ``p2p[j]`` and the nearest neighbour of ``Phi_N(j) C[:k, :k]``.

    Maps at several k from the same ``C`` (cheap: one nearest-neighbour query each); ``nn_spread``:
    the mean distance of those matches to their centroid.
    """
    from corrkit.maps import nearest_neighbors

    _, pM = pair.source.eigenbasis(C.shape[1])
    _, pN = pair.target.eigenbasis(C.shape[0])
    V = pair.source.unit_vertices
    out, points = {}, []
    for k in MULTI_K:
        q = nearest_neighbors(pN[:, :k] @ C[:k, :k], pM[:, :k])
        out[f"nn_{k}"] = np.linalg.norm(V[p2p] - V[q], axis=1)
        points.append(V[q])
    P = np.stack(points)
    out["nn_spread"] = np.linalg.norm(P - P.mean(0), axis=2).mean(0)
    return out


def spectral_distortion(source, target, p2p: np.ndarray, anchors: np.ndarray, k: int, power: float,
                        offset: float) -> np.ndarray:
    """The commute-time signal's form with ``phi_i / lambda_i^(power / 2)``: power 1 is the product's
    :func:`corrkit.confidence.commute_signal`, 2 the biharmonic distance, 0.5 a flatter weighting."""
    from corrkit.confidence import TRUST_FACTOR, _row_distances, _trusted_max

    def embed(shape):
        ev, phi = shape.eigenbasis(k)
        return phi[:, 1:k] / ev[1:k] ** (power / 2)

    EN, EM = embed(target), embed(source)
    dN = _row_distances(EN[anchors], EN)
    dM = _row_distances(EM[p2p[anchors]], EM[p2p])
    rel = np.abs(dN - dM) / (offset * np.median(dN) + dN)
    return _trusted_max(rel, anchors, TRUST_FACTOR, None)


def _training_data(extra) -> list:
    """``[(is_intra, {signal: smoothed (verts,)}, err)]`` of the training maps (``extra(pair, maps)``: raw signals)."""
    from corrkit.confidence import smooth_signals

    intra = set(pair_set("train_intra"))
    data = []
    for spec in pair_set("train"):
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        base = feature_file("ifm", "train", name, "auto")
        maps = load_maps("ifm", "train", name, "auto")
        if maps is None or not base.exists():
            continue
        p = load_pair(spec)
        with np.load(base) as b:
            raw = {"distortion": b["distortion"], "residual": b["residual"]}
            verts, err = b["verts"], b["err"]
        raw.update(extra(p, maps))
        sm = smooth_signals(p.target, raw, 3e-3)
        sm.update({f"{k}@0.001": v for k, v in smooth_signals(p.target, raw, 1e-3).items() if k in AT_1E3})
        data.append((spec in intra, {k: v[verts] for k, v in sm.items()}, err))
        print(f"# {name}", file=sys.stderr, flush=True)
    return data


def _fit_line(data, names: list[str]) -> str:
    from corrkit.confidence import _EPS

    X = [np.stack([np.log(_EPS + f[n]) for n in names], 1) for _, f, _ in data]
    c0, c = fit_model(np.concatenate(X), np.concatenate([e for *_, e in data]))
    recs = [(-(c0 + x @ c), e) for x, (_, _, e) in zip(X, data, strict=True)]
    si = scores([r for r, (is_intra, *_) in zip(recs, data, strict=True) if is_intra])
    return _line("fit " + "+".join(names), scores(recs), _good(recs),
                 f" | intra {si['spearman_pooled']:.3f}/{si['spearman_pair']:.3f}/{si['auroc']:.3f}"
                 f"  c0={c0:.3f} c={np.round(c, 3).tolist()}")


def fit() -> int:
    """Single-signal scores and fits next to distortion + residual (see the module docstring)."""
    from corrkit.confidence import ANCHORS, commute_signal, target_anchors

    def extra(p, maps):
        name = p.name
        raw = {}
        path = signal_file(name)
        if path.exists():
            with np.load(path) as d:
                raw.update({k: d[k] for k in d.files})
        raw.update(ensemble_signals(p, maps["p2p"], maps["history"]))
        raw.update(multik_signals(p, maps["p2p"], maps["C"]))
        anchors = target_anchors(p.target, ANCHORS)
        raw["commute"] = commute_signal(p.source, p.target, maps["p2p"], anchors)
        for k in COMMUTE_VARIANTS:
            raw[f"commute_{k}"] = commute_signal(p.source, p.target, maps["p2p"], anchors, k)
        return raw

    data = _training_data(extra)
    print(f"{len(data)} training maps (automatic setting, IFM), smoothing 3e-3 (@0.001: 1e-3); "
          "fits: all pairs, then the same fit on the one-subject pairs (intra)")
    for name in sorted(data[0][1]):
        recs = [(f[name], e) for _, f, e in data]
        print(_line(name, scores(recs), _good(recs)), flush=True)
    for combo in COMBOS:
        print(_fit_line(data, combo.split(",")), flush=True)
    return 0


def grid() -> int:
    """The spectral-distance variants (k, power, offset), map-level signals, and weight grids of the extras."""
    from corrkit.confidence import _EPS, ANCHORS, target_anchors

    def extra(p, maps):
        anchors = target_anchors(p.target, ANCHORS)
        raw = {f"spectral_p{pw:g}_k{k}_o{o:g}": spectral_distortion(p.source, p.target, maps["p2p"], anchors, k, pw, o)
               for k, pw, o in GRID}
        path = signal_file(p.name)
        if path.exists():
            with np.load(path) as d:
                raw.update({k: d[k] for k in d.files if k in WEIGHT_GRID})
        raw.update({k: v for k, v in ensemble_signals(p, maps["p2p"], maps["history"]).items() if k in WEIGHT_GRID})
        return raw

    data = _training_data(extra)
    print(f"{len(data)} training maps; spectral distortion variants added to distortion + residual")
    for name in sorted(n for n in data[0][1] if n.startswith("spectral")):
        alone = scores([(f[name], e) for _, f, e in data])["spearman_pooled"]
        print(f"alone {alone:.3f} | " + _fit_line(data, ["distortion", "residual", name]), flush=True)
    # map-level signals: the median / mean / 90th percentile of a smoothed signal over the pair, per vertex
    for name in ("distortion", "residual"):
        for label, fn in (("median", np.median), ("mean", np.mean), ("q90", lambda x: np.quantile(x, 0.9))):
            for _, f, _ in data:
                f[f"{name}_{label}"] = np.full(len(f[name]), fn(f[name]))
            print(_fit_line(data, ["distortion", "residual", f"{name}_{label}"]), flush=True)
    # weights of an extra signal next to the fixed ratio 0.625 of the two (Spearman depends on ratios only)
    base = [(np.log(_EPS + f["distortion"]) + 0.625 * np.log(_EPS + f["residual"]), e) for _, f, e in data]
    for name in WEIGHT_GRID:
        for w in (-0.1, 0.05, 0.1, 0.2, 0.5):
            recs = [(b + w * np.log(_EPS + f[name]), e) for (b, e), (_, f, _) in zip(base, data, strict=True)]
            sc = scores(recs)
            print(f"weight {name} {w:+.2f}: pooled {sc['spearman_pooled']:.3f} per pair {sc['spearman_pair']:.3f} "
                  f"AUROC {sc['auroc']:.3f}", flush=True)
    for w in (-0.2, 0.1, 0.2):  # an interaction term of the two
        recs = [(b + w * np.log(_EPS + f["distortion"]) * np.log(_EPS + f["residual"]), e)
                for (b, e), (_, f, _) in zip(base, data, strict=True)]
        sc = scores(recs)
        print(f"interaction {w:+.2f}: pooled {sc['spearman_pooled']:.3f} per pair {sc['spearman_pair']:.3f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    command = (argv if argv is not None else sys.argv[1:] or ["fit"])[0]
    if command == "signals":
        compute_signals()
        return 0
    return grid() if command == "grid" else fit()


if __name__ == "__main__":
    raise SystemExit(main())
