"""Several starts for a partial target, chosen by the geodesic distortion (issue 14, training pairs).

For each random training pair (source i, target j cut by ``partial_shapes.cut``), one JSON line per
start hypothesis (:func:`corrkit.partial_select.start_hypotheses`: grown anchors, landmarks alone,
mirror image, each landmark left out) with its error on the kept part (``init``, ground truth) and
its distortion (``score``, :class:`corrkit.partial_select.MapDistortion`, no ground truth). With
``--refine``, partial-aware IFM runs from each start (the ratio read off its map, as the product)
and every state's error, distortion and IFM energy are kept (``states``), so that rules choosing a
start, or a state, by the distortion can be compared offline (``--report``).

    python benchmarks/partial_hypotheses_study.py --pairs 20 --refine \\
        --out benchmarks/results/partial_hypotheses_train.jsonl
    python benchmarks/partial_hypotheses_study.py --report benchmarks/results/partial_hypotheses_train.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import partial_shapes  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402

#: Orientation weights of the candidate start rules (distortion + w (1 - orientation)): only the
#: default, the landmarks alone and the starts one of these rules picks are refined (time).
CANDIDATE_WEIGHTS = (0.0, 0.02, 0.05, 0.2)


def run_pair(i: int, j: int, evaluator, refine: bool, rounds: int, cheap: bool) -> list[dict]:
    """The records of every hypothesis of the pair (source i, cut of target j).

    ``cheap``: each start is also refined by :func:`corrkit.partial_select.cheaply_refined` and scored
    (``cheap_*``); the full IFM then runs from the default and from the starts the candidate rules
    pick by the cheap scores, without per-state scores (time).
    """
    from corrkit.partial import Partiality, map_area_ratio
    from corrkit.partial_init import RATIO_MARGIN
    from corrkit.partial_refine import init_from_map
    from corrkit.partial_select import MapDistortion, cheaply_refined, start_hypotheses
    from corrkit.pipeline import refine as run_refiner

    M, T, _, _, lm, gt, fraction = cut_target_pair(i, j)
    error = kept_error(evaluator, i, M, gt)

    def ratio_of(land):
        return min(map_area_ratio(T, M, np.arange(T.n_vertices), land) * (1 + RATIO_MARGIN), 1.0)

    t = time.perf_counter()
    score = MapDistortion(T, M, lm_part=lm[:, 1], lm_full=lm[:, 0])
    hyps = start_hypotheses(T, M, lm[:, 1], lm[:, 0], rounds)
    start_s = time.perf_counter() - t
    out = []
    scored = [(score(land), score.orientation(land)) for _, land, *_ in hyps]
    chosen = {"anchors", "landmarks"} | {hyps[int(np.argmin([d + w * (1 - o) for d, o in scored]))][0]
                                         for w in CANDIDATE_WEIGHTS}
    refined = []
    if cheap:
        chosen = {"anchors"}
        for _, land, *_ in hyps:
            t = time.perf_counter()
            p = cheaply_refined(M, T, land, lm, ratio_of(land), 30)
            refined.append((p, score(p), score.orientation(p), time.perf_counter() - t))
        chosen |= {hyps[int(np.argmin([r[1] + w * (1 - r[2]) for r in refined]))][0] for w in CANDIDATE_WEIGHTS}
    for n, ((name, land, *_), (dist, orient)) in enumerate(zip(hyps, scored, strict=True)):
        rec = {"hypothesis": name, "cut": partial_shapes.CUT, "source": i, "target": j, "fraction": fraction,
               "landmarks": int(len(lm)), "init": error(land), "score": dist, "orient": orient,
               "start_s": start_s}
        if cheap:
            p, d, o, sec = refined[n]
            rec.update(cheap_error=error(p), cheap_score=d, cheap_orient=o, cheap_s=sec)
        if refine and name in chosen:
            t = time.perf_counter()
            ratio = ratio_of(land)
            init = init_from_map(M, T, land, Partiality("target", ratio), 30, lm)
            states = []
            for st in run_refiner(M, T, init, "ifm", {"partial": "target", "partial_ratio": ratio}):
                if cheap and not st.final:
                    continue
                p2p = st.p2p
                states.append({"step": st.step, "k": st.k, "energy": float(st.energy), "error": error(p2p),
                               "score": score(p2p), "orient": score.orientation(p2p)})
            rec.update(ratio=ratio, mean=states[-1]["error"], final_score=states[-1]["score"],
                       final_orient=states[-1]["orient"], states=states,
                       seconds=time.perf_counter() - t)
        out.append(rec)
    return out


def _pick(hs: list[dict], w: float, final: bool = False) -> dict:
    """The hypothesis of least distortion + ``w`` (1 - orientation), at the start or after IFM."""
    if final:
        hs = [h for h in hs if "mean" in h]
        return min(hs, key=lambda h: h["final_score"] + w * (1 - h["final_orient"]))
    return min(hs, key=lambda h: h["score"] + w * (1 - h["orient"]))


def _best_state(states: list[dict], w: float, margin: float) -> dict:
    """The final state, unless an earlier one scores lower by more than ``margin`` (relative)."""
    def value(s):
        return s["score"] + w * (1 - s["orient"])
    best = min(states, key=value)
    return best if value(best) < (1 - margin) * value(states[-1]) else states[-1]


def report(path: str) -> None:
    """Print the selection rules' mean errors (kept part, x 1000) over the pairs of the records."""
    pairs = partial_shapes.records_by_pair(path)
    res: dict = {}
    for key, hs in sorted(pairs.items()):
        by = {h["hypothesis"]: h for h in hs}
        base = by["anchors"]
        line = {"default start": base["init"], "start oracle": min(h["init"] for h in hs)}
        for w in CANDIDATE_WEIGHTS:
            line[f"start by score w={w}"] = _pick(hs, w)["init"]
        if "cheap_score" in base:
            for w in CANDIDATE_WEIGHTS:
                pick = min(hs, key=lambda h: h["cheap_score"] + w * (1 - h["cheap_orient"]))
                line[f"cheap: IFM from the start whose cheap refinement scores best, w={w}"] = pick.get("mean", np.nan)
            line["cheap: oracle of the cheap refinements"] = min(h["cheap_error"] for h in hs)
        if "mean" in base and "cheap_score" not in base:
            line["default IFM"] = base["mean"]
        if "mean" in base:
            line["default IFM (all)"] = base["mean"]
        if "mean" in base and "cheap_score" not in base:
            line["IFM oracle (refined ones)"] = min(h["mean"] for h in hs if "mean" in h)
            for w in CANDIDATE_WEIGHTS:
                line[f"IFM from start by score w={w}"] = _pick(hs, w).get("mean", np.nan)
            for w in CANDIDATE_WEIGHTS:
                some = [h for h in hs if h["hypothesis"] in ("anchors", "landmarks") or h is _pick(hs, w)]
                line[f"IFM of {{anchors, landmarks, start pick}}, by final score w={w}"] = _pick(some, w, True)["mean"]
            for w in (0.0, 0.05):
                for margin in (0.0, 0.1):
                    line[f"default IFM, best state w={w} margin={margin}"] = _best_state(
                        base["states"], w, margin)["error"]
        print(f"{key[0]:02d}->{key[1]:02d} lm {base['landmarks']} default {1000 * base.get('mean', np.nan):5.1f} "
              + " ".join(f"{h['hypothesis']}:{1000 * h['init']:.0f}/{h['score']:.3f}/{h['orient']:.2f}"
                         + (f">{1000 * h['mean']:.0f}/{h['final_score']:.3f}/{h['final_orient']:.2f}"
                            if "mean" in h else "") for h in hs))
        for k, v in line.items():
            res.setdefault(k, []).append(v)
    print(f"{len(pairs)} pairs")
    for k, v in res.items():
        v = np.array(v)
        print(f"{k:70s} {1000 * np.nanmean(v):6.1f}  (n={int(np.isfinite(v).sum())})")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=20, help="first N random training pairs (ifm_common.train_pairs)")
    ap.add_argument("--skip", type=int, default=0, help="skip the first N of them")
    ap.add_argument("--only-landmarks", type=int, default=0, help="only cuts keeping this many landmarks (0: all)")
    ap.add_argument("--refine", action="store_true", help="also run partial-aware IFM from each start")
    ap.add_argument("--rounds", type=int, default=16)
    ap.add_argument("--cheap", action="store_true", help="score each start after the cheap refinement")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--out")
    ap.add_argument("--report")
    args = ap.parse_args(argv)
    if args.report:
        report(args.report)
        return
    partial_shapes.CUT = args.cut
    evaluator = ic.Evaluator()

    def describe(recs: list[dict]) -> str:
        return " ".join(
            f"{r['hypothesis']}: {1000 * r['init']:.0f}/{r['score']:.3f}/{r['orient']:.2f}"
            + (f"->{1000 * r['mean']:.0f}/{r['final_score']:.3f}/{r['final_orient']:.2f}" if "mean" in r else "")
            for r in recs)

    partial_shapes.run_training_cuts(
        args, lambda i, j: run_pair(i, j, evaluator, args.refine, args.rounds, args.cheap), describe)


if __name__ == "__main__":
    main()
