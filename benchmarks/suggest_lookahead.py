"""How much can any choice of click gain over a random one? A greedy look-ahead bound (issue 13, study only).

For every pair, start from the automatic setting (no landmarks) and compare, over 1 to
``--clicks`` clicks, with the fast stage of :class:`corrkit.rematch.PairSession` (IFM*, the app's
first map after a click):

- ``lookahead`` (an oracle; it reads the ground truth): at each click try ``--candidates``
  farthest-point target vertices (Euclidean, seed 0, those already clicked skipped) plus the
  product's first ``--top`` suggestions on the current map; place each candidate's true match,
  re-match, and keep the candidate whose map has the lowest TRUE mean error. Greedy: the next
  click starts from the kept map. Every candidate's error is recorded with cheap features of the
  candidate on the current map (confidence, unreliable mass, distance to the nearest landmark,
  the current true error there, its rank among the suggestions), for the analysis of what the
  oracle's picks have in common;
- ``suggested``: the first product suggestion, every click (as ``simulated_user.py``);
- ``fps``: farthest-point order;
- ``random``: uniform target vertices, ``--seeds`` seeds (seed s draws as
  ``simulated_user.py --seed s``, so seed 0 is that script's random row).

One JSON line per (pair, placement[, seed]) so a cut-off run leaves usable records::

    python benchmarks/suggest_lookahead.py run --pairs train --clicks 3 --candidates 30 --top 5 --seeds 6 \\
        --out benchmarks/results/suggest_lookahead_train.jsonl
    python benchmarks/suggest_lookahead.py report benchmarks/results/suggest_lookahead_train.jsonl

Training pairs only (FAUST_r 0-79; ``correction_common.TRAIN_INTRA`` / ``TRAIN_INTER``, taken
alternately so a partial run holds both kinds).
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


def _pairs(which: str) -> list[tuple[int, int]]:
    """Training pairs, intra and inter alternating (``train``), or one kind."""
    if which == "train_intra":
        return list(TRAIN_INTRA)
    if which == "train_inter":
        return list(TRAIN_INTER)
    out = []
    for a, b in zip(TRAIN_INTRA, TRAIN_INTER, strict=True):
        out += [a, b]
    return out


class Runner:
    """One pair's session and helpers: re-match with landmarks, error, candidate features."""

    def __init__(self, pair):
        from corrkit.rematch import PairSession

        self.pair = pair
        self.session = PairSession(pair.source, pair.target)
        self.session.prepare()
        self.start = self.match([])
        self.rematches = 0

    def match(self, landmarks: list[tuple[int, int]]):
        lm = np.array(landmarks) if landmarks else None
        return list(self.session.rematch(lm))[-1]

    def error(self, result) -> float:
        return self.pair.mean_error(result.p2p)

    def features(self, result, landmarks, candidates: list[int], suggestions: np.ndarray) -> dict:
        """Per candidate target vertex: confidence, unreliable mass, distance to landmarks, true error there."""
        from corrkit.constraints import landmark_distances
        from corrkit.suggest import unreliable_mass

        target = self.pair.target
        conf = self.session.confidence(result)
        mass = unreliable_mass(target, conf)
        scale = np.sqrt(target.area)
        if landmarks:
            dist = landmark_distances(target, [t for _, t in landmarks]).min(axis=0) / scale
        else:
            dist = np.full(target.n_vertices, np.nan)
        verts, err = self.pair.vertex_errors(result.p2p)
        err_at = np.full(target.n_vertices, np.nan)
        err_at[verts] = err
        rank = {int(j): r for r, j in enumerate(suggestions)}
        return {int(j): {"conf": float(conf[j]), "mass": float(mass[j]), "dist": float(dist[j]),
                         "err_here": float(err_at[j]), "suggest_rank": rank.get(int(j))} for j in candidates}


def lookahead(run: Runner, clicks: int, n_candidates: int, top: int) -> dict:
    """The greedy look-ahead oracle's curve, with every candidate's outcome per click."""
    from corrkit.geometry import farthest_point_sampling

    pair = run.pair
    fps = [int(j) for j in farthest_point_sampling(pair.target.vertices, n_candidates + clicks, 0)]
    result, landmarks = run.start, []
    errors, picks, steps, rematches = [run.error(result)], [], [], 0
    for _ in range(clicks):
        taken = {t for _, t in landmarks}
        sugg = run.session.suggestions(result, top)
        cands = [j for j in fps if j not in taken][:n_candidates]
        cands += [int(j) for j in sugg if int(j) not in cands]
        feats = run.features(result, landmarks, cands, sugg)
        best, rows = None, []
        for j in cands:
            src, tgt = pair.true_match(j)
            if tgt in taken:
                continue
            r = run.match(landmarks + [(src, tgt)])
            rematches += 1
            e = run.error(r)
            rows.append({"j": j, "src": src, "tgt": tgt, "error": e, "fps": j in fps, **feats[j]})
            if best is None or e < best[0]:
                best = (e, (src, tgt), r, j)
        e, lm, result, j = best
        landmarks.append(lm)
        errors.append(e)
        picks.append(j)
        steps.append(rows)
    return {"errors": errors, "picks": picks, "candidates": steps, "rematches": rematches}


def sequence(run: Runner, clicks: int, placement: str, seed: int = 0) -> dict:
    """The curve of one ground-truth-free placement: ``suggested``, ``fps`` or ``random`` (seeded)."""
    from corrkit.geometry import farthest_point_sampling

    pair = run.pair
    n = pair.target.n_vertices
    rng = np.random.default_rng(seed + sum(map(ord, pair.name)))  # as simulated_user.py --seed
    order = farthest_point_sampling(pair.target.vertices, clicks, 0) if placement == "fps" else None
    result, landmarks, errors, picks = run.start, [], [run.error(run.start)], []
    for c in range(clicks):
        taken = {t for _, t in landmarks}
        if placement == "suggested":
            j = int(run.session.suggestions(result, 1)[0])
        elif placement == "random":
            j = int(rng.integers(n))
            while j in taken:
                j = int(rng.integers(n))
        else:
            j = int(order[c])
        src, tgt = pair.true_match(j)
        picks.append([j, src, tgt])
        if tgt in taken:
            errors.append(errors[-1])
            continue
        landmarks.append((src, tgt))
        result = run.match(landmarks)
        errors.append(run.error(result))
    return {"errors": errors, "picks": picks}


def run_all(which: str, out: Path, clicks: int, n_candidates: int, top: int, seeds: int, limit: int | None,
            placements: list[str]) -> None:
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done.add((r["pair"], r["placement"], r.get("seed")))
    out.parent.mkdir(parents=True, exist_ok=True)
    for spec in _pairs(which)[:limit]:
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        kind = "intra" if spec in TRAIN_INTRA else "inter"
        todo = []
        for p in placements:
            for s in (range(seeds) if p == "random" else [None]):
                if (name, p, s) not in done:
                    todo.append((p, s))
        if not todo:
            continue
        t = time.perf_counter()
        run = Runner(load_pair(spec))
        for p, s in todo:
            t1 = time.perf_counter()
            rec = lookahead(run, clicks, n_candidates, top) if p == "lookahead" else sequence(run, clicks, p, s or 0)
            rec.update({"pair": name, "kind": kind, "placement": p, "seed": s, "seconds": time.perf_counter() - t1,
                        "candidates_n": n_candidates, "top": top})
            with out.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            print(f"{name} {p}{'' if s is None else s}: " + " ".join(f"{1000 * e:.1f}" for e in rec["errors"])
                  + f" ({rec['seconds']:.0f} s)", flush=True)
        print(f"{name} done in {time.perf_counter() - t:.0f} s", flush=True)


def load(path: Path) -> list[dict]:
    """The records of a run (one per pair and placement; random: one per seed)."""
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def report(path: Path) -> str:
    """Mean error per click by kind and placement; random as the mean over seeds with its spread."""
    recs = load(path)
    have_all = {r["pair"] for r in recs if r["placement"] == "lookahead"}
    lines = []
    for kind in ("intra", "inter", "all"):
        sel = [r for r in recs if r["pair"] in have_all and (kind == "all" or r["kind"] == kind)]
        pairs = sorted({r["pair"] for r in sel})
        if not pairs:
            continue
        lines.append(f"**{kind}** ({len(pairs)} pairs with the look-ahead): mean error (x 1e-3) after 0..c clicks")
        lines.append("")
        rows = {}
        for p in ("lookahead", "suggested", "fps"):
            curves = [r["errors"] for r in sel if r["placement"] == p]
            if len(curves) == len(pairs):
                rows[p] = 1000 * np.array(curves).mean(0)
        rnd = [r for r in sel if r["placement"] == "random"]
        seeds = sorted({r["seed"] for r in rnd})
        per_seed = []
        for s in seeds:
            curves = [r["errors"] for r in rnd if r["seed"] == s]
            if len(curves) == len(pairs):
                per_seed.append(1000 * np.array(curves).mean(0))
        width = len(next(iter(rows.values())))
        lines.append("| placement | " + " | ".join(str(c) for c in range(width)) + " |")
        lines.append("|---|" + "---|" * width)
        for p, m in rows.items():
            lines.append(f"| {p} | " + " | ".join(f"{v:.1f}" for v in m) + " |")
        if per_seed:
            S = np.array(per_seed)
            lines.append(f"| random, mean of {len(S)} seeds (min-max of seed means) | " + " | ".join(
                f"{a:.1f} ({b:.1f}-{c:.1f})" for a, b, c in zip(S.mean(0), S.min(0), S.max(0), strict=True)) + " |")
            # the same without pairs whose random sequence mirrored a map (> 50 at some click)
        if "lookahead" in rows and per_seed:
            rm = np.array(per_seed).mean(0)
            gains = ", ".join(f"{c} clicks {100 * (1 - rows['lookahead'][c] / rm[c]):.0f} %"
                              for c in range(1, width))
            lines.append("")
            lines.append(f"look-ahead below random (mean of seeds): {gains}")
            if "suggested" in rows:
                g2 = ", ".join(f"{c}: {100 * (1 - rows['suggested'][c] / rm[c]):.0f} %" for c in range(1, width))
                lines.append(f"suggested below random: {g2}")
        lines.append("")
    lines += per_pair(recs, have_all)
    return "\n".join(lines)


def per_pair(recs: list[dict], pairs: set[str]) -> list[str]:
    """Per pair at the last click: look-ahead and suggested against the mean of the random seeds."""
    lines = ["| pair | kind | click 0 | look-ahead | suggested | fps | random: mean of seeds (min-max) | "
             "look-ahead gain | suggested gain |", "|---|---|---|---|---|---|---|---|---|"]
    gains, sgains = [], []
    for name in sorted(pairs):
        by = {(r["placement"], r["seed"]): r for r in recs if r["pair"] == name}
        rnd = np.array([r["errors"][-1] for (p, _), r in by.items() if p == "random"])
        if not len(rnd) or ("suggested", None) not in by or ("fps", None) not in by:
            continue
        la, sg, fp = (1000 * by[(p, None)]["errors"][-1] for p in ("lookahead", "suggested", "fps"))
        rnd = 1000 * rnd
        g, gs = 1 - la / rnd.mean(), 1 - sg / rnd.mean()
        gains.append(g)
        sgains.append(gs)
        head = by[("lookahead", None)]
        lines.append(f"| {name} | {head['kind']} | {1000 * head['errors'][0]:.1f} "
                     f"| {la:.1f} | {sg:.1f} | {fp:.1f} | {rnd.mean():.1f} ({rnd.min():.1f}-{rnd.max():.1f}) "
                     f"| {100 * g:.0f} % | {100 * gs:.0f} % |")
    if gains:
        lines += ["", f"per-pair gain at the last click, look-ahead: mean {100 * np.mean(gains):.0f} %, median "
                  f"{100 * np.median(gains):.0f} %, range {100 * min(gains):.0f}-{100 * max(gains):.0f} %; suggested: "
                  f"mean {100 * np.mean(sgains):.0f} %, median {100 * np.median(sgains):.0f} %"]
    return lines


def analyse(path: Path) -> str:
    """What the look-ahead's picks have in common: per click, the Spearman correlation (over the
    candidates of one pair, averaged over pairs) between each feature and the error after the
    click, and the share of picks that are also the best candidate by that feature."""
    from scipy.stats import spearmanr

    recs = [r for r in load(path) if r["placement"] == "lookahead"]
    feats = ("conf", "mass", "dist", "err_here")
    lines = ["| click | pairs | " + " | ".join(f"Spearman(error after, {f})" for f in feats)
             + " | pick among top 5 suggestions | best candidate's gain over the candidates' mean |",
             "|---|---|" + "---|" * (len(feats) + 2)]
    width = min(len(r["candidates"]) for r in recs)
    for c in range(width):
        rho = {f: [] for f in feats}
        in_sugg, spread = [], []
        for r in recs:
            rows = r["candidates"][c]
            err = np.array([x["error"] for x in rows])
            for f in feats:
                v = np.array([np.nan if x[f] is None else x[f] for x in rows], dtype=float)
                ok = np.isfinite(v)
                if ok.sum() > 5 and np.ptp(v[ok]) > 0:
                    rho[f].append(spearmanr(v[ok], err[ok]).statistic)
            best = rows[int(np.argmin(err))]
            in_sugg.append(best["suggest_rank"] is not None)
            spread.append(1 - err.min() / err.mean())
        cells = [f"{np.mean(rho[f]):+.2f}" if rho[f] else "-" for f in feats]
        lines.append(f"| {c + 1} | {len(recs)} | " + " | ".join(cells)
                     + f" | {100 * np.mean(in_sugg):.0f} % | {100 * np.mean(spread):.0f} % |")
    lines += ["", best_of_k(recs)]
    return "\n".join(lines)


def best_of_k(recs: list[dict], ks: tuple[int, ...] = (1, 2, 5, 10, 20, 35)) -> str:
    """Click 1 (every candidate starts from the same map): the expected best error among k candidates
    drawn without replacement, mean over pairs, against the click-0 error. If it flattens by
    k = 35, more candidates would not lower the look-ahead bound much."""
    from math import comb

    out = {k: [] for k in ks}
    e0 = []
    for r in recs:
        err = np.sort([x["error"] for x in r["candidates"][0]])
        n = len(err)
        e0.append(r["errors"][0])
        for k in ks:
            if k > n:
                continue
            # P(the i-th smallest is the minimum of k drawn) = C(n-1-i, k-1) / C(n, k)
            w = np.array([comb(n - 1 - i, k - 1) for i in range(n)], dtype=float) / comb(n, k)
            out[k].append(float(w @ err))
    cells = " | ".join(f"{1000 * np.mean(v):.2f}" for v in out.values() if v)
    return ("| click 1 | click 0 | " + " | ".join(f"best of {k}" for k in ks if out[k]) + " |\n|---|---|"
            + "---|" * sum(1 for k in ks if out[k]) + f"\n| mean over {len(recs)} pairs | {1000 * np.mean(e0):.2f} | "
            + cells + " |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--pairs", default="train", choices=("train", "train_intra", "train_inter"))
    r.add_argument("--out", type=Path, default=Path("benchmarks/results/suggest_lookahead_train.jsonl"))
    r.add_argument("--placements", default="lookahead,suggested,fps,random")
    r.add_argument("--clicks", type=int, default=3)
    r.add_argument("--candidates", type=int, default=30, help="farthest-point candidates per click")
    r.add_argument("--top", type=int, default=5, help="product suggestions added to the candidates")
    r.add_argument("--seeds", type=int, default=6, help="random sequences per pair")
    r.add_argument("--limit", type=int)
    p = sub.add_parser("report")
    p.add_argument("records", type=Path)
    a = sub.add_parser("analyse")
    a.add_argument("records", type=Path)
    args = ap.parse_args(argv)
    if args.command == "run":
        from corrkit.threads import set_thread_budget

        set_thread_budget(1)
        run_all(args.pairs, args.out, args.clicks, args.candidates, args.top, args.seeds, args.limit,
                args.placements.split(","))
        return 0
    print(report(args.records) if args.command == "report" else analyse(args.records))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
