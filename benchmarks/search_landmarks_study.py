"""Training study: a landmark term in the hypothesis search's coarse ranking (issues 16 and 13).

For each training pair (``correction_common.TRAIN_PAIRS``, cross-subject ones first, FAUST_r shapes 0-79 only) and three
ways of choosing l = 1..5 correct landmarks, the search of the ``fmap`` initialiser
(:func:`corrkit.hypotheses.search_hypotheses`, the product's code and constants, fitted with the
landmarks) is run once and every candidate's coarse map is recorded: its ranking scores, its
per-landmark residuals (:func:`corrkit.map_scores.landmark_residuals`) and, for the study only, its
error against the ground truth and the mirrored ground truth. Placements, as in
``benchmarks/simulated_user.py``:

- ``gt``: ground-truth rows drawn at random (the rows of ``search_landmarks_train.py``);
- ``fps``: farthest-point order on the target (seed 0), each vertex's true match;
- ``random``: target vertices drawn as the simulated user's ``random`` placement draws them.

Landmarks are nested (the first l of one draw). Rules are then compared offline (``--report``):
the error of the candidate each rule selects, and the flips (error > 50 x 1e-3 and nearer the
mirrored ground truth than the true one).

    python benchmarks/search_landmarks_study.py --out benchmarks/results/search_landmarks_study.jsonl
    python benchmarks/search_landmarks_study.py --report benchmarks/results/search_landmarks_study.jsonl [--compact]
    python benchmarks/search_landmarks_study.py --simuser benchmarks/results/simulated_user_train.jsonl

``selected_old`` in a record is the selection of the code that ran it: the landmark-free rule for
the first 166 records, the landmark term for the later ones; the report recomputes every rule.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import TRAIN_INTER, TRAIN_INTRA, load_pair  # noqa: E402
from ifm_common import recorded_keys  # noqa: E402

COUNTS = (1, 2, 3, 4, 5)
PLACEMENTS = ("fps", "random", "gt")
#: cross-subject pairs first: they are the ones that flip, so a cut-short run still holds them
PAIRS = TRAIN_INTER + TRAIN_INTRA
VALUES = {"descriptor_k": 100, "n_descriptors": 100, "subsample": 5, "landmark_energies": 16,
          "descriptor_file": "{stem}.npy"}  # descriptor_fmap's defaults
KINDS = ("absolute", "relative", "rank")  # landmark_residuals variants recorded per candidate
VARIANT = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}


def landmark_orders(pair, i: int, j: int) -> dict[str, np.ndarray]:
    """``{placement: (5, 2) [source, target]}`` nested landmark orders of one pair."""
    from corrkit.geometry import farthest_point_sampling

    rows = np.random.default_rng(1000 * i + j).choice(len(pair.gt_source), max(COUNTS), replace=False)
    out = {}
    order = farthest_point_sampling(pair.target.vertices, max(COUNTS), 0)
    out["fps"] = np.array([pair.true_match(int(v)) for v in order])
    rng = np.random.default_rng(0 + sum(map(ord, pair.name)))  # simulated_user.run_pair's seed
    picked: list[tuple[int, int]] = []
    while len(picked) < max(COUNTS):
        v = int(rng.integers(pair.target.n_vertices))
        if v in {t for _, t in picked}:
            continue
        m = pair.true_match(v)
        if m[1] not in {t for _, t in picked}:
            picked.append(m)
    out["random"] = np.array(picked)
    out["gt"] = np.stack([pair.gt_source[rows], pair.gt_target[rows]], axis=1)
    return out


def run(out: Path, limit: int | None) -> None:
    """Append one JSON line per (pair, placement, count) with every candidate's scores and errors."""
    from corrkit.datasets import load_dataset
    from corrkit.evaluation import mean_geodesic_error
    from corrkit.hypotheses import DescriptorFit, search_hypotheses
    from corrkit.initial import fit_terms
    from corrkit.map_scores import LandmarkGeometry
    from corrkit.maps import nearest_neighbors
    from corrkit.sampled_pair import SampledPair
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    data = load_dataset("faust_r", cache_shapes=False)
    done = recorded_keys(out, lambda r: (tuple(r["pair"]), r["placement"], r["landmarks"]))
    for i, j in PAIRS[:limit]:
        assert i < 80 and j < 80  # training shapes only
        if all(((i, j), p, c) in done for p in PLACEMENTS for c in COUNTS):
            continue
        pair = load_pair((i, j), data)
        a, b = f"tr_reg_{i:03d}", f"tr_reg_{j:03d}"
        ms, mt = data.ground_truth(a, b, symmetric=True, shapes=(pair.source, pair.target))
        for placement, order in landmark_orders(pair, i, j).items():
            for count in COUNTS:
                if ((i, j), placement, count) in done:
                    continue
                t = time.perf_counter()
                lm = order[:count]
                fit = DescriptorFit(fit_terms(pair.source, pair.target, lm, 30, "wks", VALUES, True, True))
                best, cands, _ = search_hypotheses(pair.source, pair.target, fit, VARIANT, landmarks=lm)
                sp = SampledPair.build(pair.source, pair.target, 50, 500, 0)
                lmg = LandmarkGeometry.build(sp, lm)
                full_N = pair.target.eigenbasis(50)[1]
                rec = {"pair": [i, j], "placement": placement, "landmarks": count, "lm": lm.tolist(),
                       "selected_old": best, "candidates": []}
                cache: dict[bytes, tuple] = {}
                for c in cands:
                    key = c.q.tobytes()
                    if key not in cache:
                        p2p = sp.idx_M[nearest_neighbors(full_N[:, :50], sp.phi_M @ c.C.T)]
                        p2p[lm[:, 1]] = lm[:, 0]
                        cache[key] = (mean_geodesic_error(p2p, pair.gt_source, pair.gt_target, pair.source),
                                      mean_geodesic_error(p2p, ms, mt, pair.source),
                                      {kind: study_residuals(lmg, c.q, kind).tolist() for kind in KINDS})
                    err, mir, res = cache[key]
                    rec["candidates"].append({"label": c.label, **c.scores, "residuals": res, "error": err,
                                              "mirrored": mir})
                rec["seconds"] = time.perf_counter() - t
                with out.open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                e = [1e3 * c["error"] for c in rec["candidates"]]
                print(f"{i}-{j} {placement} {count}: fit {e[0]:.0f} old {e[best]:.0f} best {min(e):.0f} "
                      f"({rec['seconds']:.1f} s)", flush=True)


def study_residuals(lmg, q: np.ndarray, kind: str) -> np.ndarray:
    """Per-landmark residuals of ``kind``: ``relative`` is the product's
    (:func:`corrkit.map_scores.landmark_residuals`); ``absolute`` is the mean of
    ``|d_N(a, t) - d_M(q_a, s)|`` without the per-shape normalisation; ``rank`` is ``1 -`` the
    Spearman correlation of the two distances. Both lost on training and live here only."""
    from corrkit.map_scores import landmark_residuals

    dN, dM = lmg.D_N, lmg.D_M[q]
    if kind == "relative":
        return landmark_residuals(lmg, q)
    if kind == "absolute":
        return np.abs(dN - dM).mean(axis=0)
    if kind == "rank":
        rN = np.argsort(np.argsort(dN, axis=0), axis=0).astype(float)
        rM = np.argsort(np.argsort(dM, axis=0, kind="stable"), axis=0).astype(float)
        rN -= rN.mean(axis=0)
        rM -= rM.mean(axis=0)
        rho = (rN * rM).sum(axis=0) / np.maximum(np.sqrt((rN**2).sum(axis=0) * (rM**2).sum(axis=0)), 1e-300)
        return 1.0 - rho
    raise ValueError(f"kind must be absolute, relative or rank, not {kind!r}")


def rules() -> dict[str, tuple[str | None, dict]]:
    """The landmark rules compared: ``(residual kind, coarse_rank keywords)``: the weight of the mean
    residual's excess over ``(1 + tolerance)`` times the smallest, over its median; the margin a
    relative hard gate (``inf``: none)."""
    out: dict[str, tuple[str | None, dict]] = {
        "no landmark term (before)": (None, {"landmark_weight": 0.0})}
    for kind in KINDS:
        for w in (0.5, 1.0, 2.0, 4.0):
            for tol in (0.0, 0.1, 0.25, 0.5):
                out[f"{kind}, weight {w:g}, tolerance {tol:g}"] = (
                    kind, {"landmark_weight": w, "landmark_tolerance": tol})
        for m in (0.25, 0.5, 1.0):
            out[f"{kind}, margin {m:g}"] = (kind, {"landmark_weight": 0.0, "landmark_margin": m})
    return out


def evaluate(recs: list[dict], rule: tuple[str | None, dict]) -> list[tuple[float, float]]:
    """``[(error, mirrored error)]`` of the candidate ``rule`` selects, per record."""
    from corrkit.hypotheses import Candidate, coarse_rank

    kind, params = rule
    out = []
    for r in recs:
        cands = []
        for c in r["candidates"]:
            scores = {k: c[k] for k in ("embedding", "laplacian", "orientation")}
            if kind is not None:
                scores["landmarks"] = float(np.mean(c["residuals"][kind]))
            cands.append(Candidate(c["label"], np.zeros((1, 1)), scores=scores))
        margin = params.get("landmark_margin")
        value = coarse_rank(cands, **{k: v for k, v in params.items() if k != "landmark_margin"})
        if margin is not None:  # the hard gate that lost: contradicting candidates rank last
            res = np.array([c.scores["landmarks"] for c in cands])
            value = np.where(res <= res.min() * (1.0 + margin), value, value + np.abs(value).max() + 1.0)
        best = int(np.argmin(value))
        out.append((r["candidates"][best]["error"], r["candidates"][best]["mirrored"]))
    return out


def is_flip(err: float, mir: float) -> bool:
    """Error above 50 x 1e-3 and nearer the mirrored ground truth than the true one."""
    return err > 0.05 and mir < err


#: The rows of ``--report --compact`` (docs/studies/auto_search.md): the chosen rule and its neighbours.
COMPACT = ("no landmark term (before)", "relative, weight 1, tolerance 0.1", "relative, weight 1, tolerance 0",
           "relative, weight 2, tolerance 0.1", "absolute, weight 1, tolerance 0.1", "rank, weight 1, tolerance 0.1",
           "relative, margin 0.5")


def report(path: Path, compact: bool = False) -> None:
    """Markdown tables: per rule, per landmark count and per placement, mean coarse error, > 50 and flips."""
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    table = rules()
    if compact:
        table = {name: table[name] for name in COMPACT}
    print(f"{len({tuple(r['pair']) for r in recs})} pairs, {len(recs)} landmark sets\n")
    print("| rule | " + " | ".join(f"l={c}" for c in COUNTS) + " | all: mean | > 50 | flips |")
    print("|---|" + "---|" * (len(COUNTS) + 3))
    fit_rows = {c: [(r["candidates"][0]["error"], r["candidates"][0]["mirrored"]) for r in recs
                    if r["landmarks"] == c] for c in COUNTS}
    every = [x for v in fit_rows.values() for x in v]
    print("| plain fit only (search off), its coarse map | " + " | ".join(
        f"{1e3 * np.mean([e for e, _ in v]):.1f} ({sum(is_flip(*x) for x in v)})" if v else "-"
        for v in fit_rows.values()) + f" | {1e3 * np.mean([e for e, _ in every]):.1f} | "
        f"{sum(e > 0.05 for e, _ in every)} | {sum(is_flip(*x) for x in every)} |")
    for name, rule in table.items():
        cells = []
        for c in COUNTS:
            sel = evaluate([r for r in recs if r["landmarks"] == c], rule)
            cells.append(f"{1e3 * np.mean([e for e, _ in sel]):.1f} ({sum(is_flip(*x) for x in sel)})")
        sel = evaluate(recs, rule)
        print(f"| {name} | " + " | ".join(cells) + f" | {1e3 * np.mean([e for e, _ in sel]):.1f} | "
              f"{sum(e > 0.05 for e, _ in sel)} | {sum(is_flip(*x) for x in sel)} |")
    orc = [min(c["error"] for c in r["candidates"]) for r in recs]
    fit = [(r["candidates"][0]["error"], r["candidates"][0]["mirrored"]) for r in recs]
    print(f"\noracle: mean {1e3 * np.mean(orc):.1f}, > 50: {sum(e > 0.05 for e in orc)}; plain fit: mean "
          f"{1e3 * np.mean([e for e, _ in fit]):.1f}, > 50: {sum(e > 0.05 for e, _ in fit)}, "
          f"flips {sum(is_flip(*x) for x in fit)}")
    print("\nper placement (mean coarse error, flips):\n")
    print("| rule | " + " | ".join(PLACEMENTS) + " |")
    print("|---|" + "---|" * len(PLACEMENTS))
    for name, rule in table.items():
        cells = []
        for p in PLACEMENTS:
            sel = evaluate([r for r in recs if r["placement"] == p], rule)
            cells.append(f"{1e3 * np.mean([e for e, _ in sel]):.1f} ({sum(is_flip(*x) for x in sel)})")
        print(f"| {name} | " + " | ".join(cells) + " |")


def simuser_compare(path: Path, on: str = "train_fast4_lmrank", off: str = "train_fast4_lmrank_off") -> None:
    """The simulated user on training pairs with and without the landmark term (``simulated_user.py
    run train ... --config on`` and ``--config off --no-landmark-rank``): per placement and click,
    mean error, worst pair and pairs above 50, over the pairs measured in both configurations."""
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    by = {(r["config"], r["pair"], r["placement"]): r["errors"] for r in recs}
    keys = sorted({(p, pl) for c, p, pl in by if c == on} & {(p, pl) for c, p, pl in by if c == off})
    print(f"{len({p for p, _ in keys})} training pairs; errors x 1e-3 after 0..4 clicks: mean (worst, pairs > 50), "
          "without -> with the landmark term\n")
    print("| placement | pairs | " + " | ".join(f"{c} clicks" for c in range(5)) + " |")
    print("|---|---|" + "---|" * 5)
    for placement in ("suggested", "random", "fps"):
        ks = [k for k in keys if k[1] == placement]
        if not ks:
            continue
        cells = []
        for c in range(5):
            a = 1e3 * np.array([by[(off, *k)][c] for k in ks])
            b = 1e3 * np.array([by[(on, *k)][c] for k in ks])
            cells.append(f"{a.mean():.1f} ({a.max():.0f}, {(a > 50).sum()}) → "
                         f"{b.mean():.1f} ({b.max():.0f}, {(b > 50).sum()})")
        print(f"| {placement} | {len(ks)} | " + " | ".join(cells) + " |")
    changed = [(k, c, by[(off, *k)][c], by[(on, *k)][c]) for k in keys for c in range(5)
               if abs(by[(off, *k)][c] - by[(on, *k)][c]) > 0.005]
    print("\nchanges above 5: " + (", ".join(f"{p} {pl} {c} clicks {1e3 * a:.0f} → {1e3 * b:.0f}"
                                               for (p, pl), c, a, b in changed) or "none"))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path)
    ap.add_argument("--report", type=Path)
    ap.add_argument("--limit", type=int)
    ap.add_argument("--compact", action="store_true", help="with --report: the chosen rule and its neighbours only")
    ap.add_argument("--simuser", type=Path, help="compare the simulated user's training records with/without the term")
    args = ap.parse_args()
    if args.simuser:
        simuser_compare(args.simuser)
    elif args.report:
        report(args.report, args.compact)
    else:
        run(args.out, args.limit)
