"""A simulated user correcting maps with landmarks: mean error against the number of clicks.

For every pair, start from the automatic setting (no landmarks) and repeat, for 1 to ``--clicks``
clicks: choose a target vertex, place its true match from the ground truth (the nearest target
vertex with a ground-truth row and its source point, :meth:`correction_common.Pair.true_match`),
and re-match the pair with every landmark so far through :class:`corrkit.rematch.PairSession`
(the app's path: the initial map re-fitted with the landmarks, then the refiner). Three
placements:

- ``suggested``: the first of :meth:`PairSession.suggestions` on the current map (its confidence
  and the landmarks already placed; no ground truth is used to choose);
- ``random``: a target vertex drawn uniformly (seeded per pair), not already a landmark;
- ``fps``: farthest-point order on the target (:func:`corrkit.geometry.farthest_point_sampling`,
  seed 0): a fixed, well-spread order;
- ``oracle`` (study only, not a user's option): the suggestion rule of :mod:`corrkit.suggest` fed
  with the TRUE per-vertex error of the current map instead of the confidence (uncertainty
  ``min(error / 0.05, 1)``), i.e. what suggestions could gain with a perfect confidence.

Sets: ``faust45`` (the 45 test pairs among FAUST_r 80-89), ``cross20`` (20 cross-subject test pairs,
``correction_common.CROSS20``), ``cat_lion`` (source cat, target lion, ``lion2cat`` ground truth),
and ``train`` (the training pairs, for choosing parameters). ``--stage fast`` measures the first map
of each re-match (IFM*), ``--stage full`` the full method's (IFM, the default).

Records go to a JSON-lines file, one line per (pair, placement), so an interrupted run resumes::

    python benchmarks/simulated_user.py run faust45 cross20 cat_lion --stage full \\
        --out benchmarks/results/simulated_user.jsonl
    python benchmarks/simulated_user.py report benchmarks/results/simulated_user.jsonl \\
        --plot docs/simulated_user.png
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import load_pair, pair_set, select  # noqa: E402
from ifm_common import recorded_keys  # noqa: E402

PLACEMENTS = ("suggested", "random", "fps", "oracle")
#: The oracle's uncertainty is the true error over this (sqrt(area) units), clipped to 1.
ORACLE_BAD = 0.05


def _done(path: Path) -> set[tuple]:
    return recorded_keys(path, lambda r: (r["set"], r["pair"], r["placement"], r["config"]))


def run_pair(pair, placements, clicks: int, stage: str, refine_params: dict, seed: int,
             warm_start: str, full_at: tuple[int, ...] = ()) -> list[dict]:
    """The error curves of one pair, one record per placement (click 0 shared).

    ``full_at``: click counts at which the full method's error is also recorded (``errors_full``)
    when the clicks follow the fast stage's maps.
    """
    from corrkit.geometry import farthest_point_sampling
    from corrkit.rematch import PairSession

    session = PairSession(pair.source, pair.target, refine_params=refine_params)
    session.prepare()
    full = stage == "full"
    full_errors: dict[int, float] = {}

    def match(landmarks, click):
        want_full = full or click in full_at
        results = list(session.rematch(landmarks, full=want_full,
                                       warm_start=warm_start if landmarks is not None else "init"))
        if want_full and not full:
            full_errors[click] = pair.mean_error(results[-1].p2p)
            session.previous = results[0]
            return results[0]
        return results[-1]

    t = time.perf_counter()
    start = match(None, 0)
    base = {"error": pair.mean_error(start.p2p), "seconds": time.perf_counter() - t}
    base_full = dict(full_errors)
    records = []
    n = pair.target.n_vertices
    for placement in placements:
        rng = np.random.default_rng(seed + sum(map(ord, pair.name)))
        order = farthest_point_sampling(pair.target.vertices, clicks, 0) if placement == "fps" else None
        session.previous = start
        full_errors.clear()
        full_errors.update(base_full)
        result, landmarks = start, []
        errors, seconds, clicked = [base["error"]], [base["seconds"]], []
        for c in range(clicks):
            taken = {t for _, t in landmarks}
            if placement == "suggested":
                j = int(session.suggestions(result, 1)[0])
            elif placement == "oracle":
                verts, err = pair.vertex_errors(result.p2p)
                conf = np.ones(n)
                conf[verts] = 1.0 - np.minimum(err / ORACLE_BAD, 1.0)
                j = int(session.suggestions(result, 1, confidence=conf)[0])
            elif placement == "random":
                j = int(rng.integers(n))
                while j in taken:
                    j = int(rng.integers(n))
            else:
                j = int(order[c])
            src, tgt = pair.true_match(j)
            if tgt in taken:  # the nearest vertex with ground truth is already a landmark
                errors.append(errors[-1])
                seconds.append(0.0)
                clicked.append([j, None, None])
                continue
            landmarks.append((src, tgt))
            t = time.perf_counter()
            result = match(np.array(landmarks), c + 1)
            seconds.append(time.perf_counter() - t)
            errors.append(pair.mean_error(result.p2p))
            clicked.append([j, src, tgt])
        records.append({"placement": placement, "errors": errors, "seconds": seconds, "clicks": clicked,
                        "errors_full": {str(k): v for k, v in full_errors.items()}})
    return records


def run(sets: list[str], out: Path, placements: list[str], clicks: int, stage: str, refine_params: dict,
        seed: int, warm_start: str, config: str, limit: int | None, full_at: tuple[int, ...] = (),
        stride: int | None = None, only: set[str] | None = None) -> None:
    done = _done(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for set_name in sets:
        for spec in select(pair_set(set_name), stride, limit):
            name = spec if isinstance(spec, str) else f"{spec[0]:03d}-{spec[1]:03d}"
            if only and name not in only:
                continue
            todo = [p for p in placements if (set_name, name, p, config) not in done]
            if not todo:
                continue
            t = time.perf_counter()
            pair = load_pair(spec)
            recs = run_pair(pair, todo, clicks, stage, refine_params, seed, warm_start, full_at)
            with out.open("a") as f:
                for r in recs:
                    f.write(json.dumps({"set": set_name, "pair": name, "config": config, "stage": stage,
                                        "refine_params": refine_params, "warm_start": warm_start, **r}) + "\n")
            summary = "; ".join(f"{r['placement']} " + " ".join(f"{1000 * e:.1f}" for e in r["errors"]) for r in recs)
            print(f"{set_name} {name} ({time.perf_counter() - t:.0f} s): {summary}", flush=True)


def load_records(path: Path, config: str | None = None) -> list[dict]:
    """The records of ``config`` (all when None). ``config`` may list several labels, comma-separated:
    a later label's record replaces an earlier one's for the same set, pair and placement (a re-run
    of one placement after a change that affects only it)."""
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if config is None:
        return recs
    chosen: dict[tuple, dict] = {}
    for label in config.split(","):
        for r in recs:
            if r["config"] == label:
                chosen[(r["set"], r["pair"], r["placement"])] = r
    return list(chosen.values())


def summary(records: list[dict]) -> dict:
    """``{set: {placement: {"mean": [per click], "max": [...], "pairs": n}}}`` (errors x 1000)."""
    out: dict = {}
    for r in records:
        out.setdefault(r["set"], {}).setdefault(r["placement"], []).append(r["errors"])
    table = {}
    for set_name, by in out.items():
        table[set_name] = {}
        for placement, curves in by.items():
            width = min(len(c) for c in curves)
            E = 1000 * np.array([c[:width] for c in curves])
            table[set_name][placement] = {"mean": E.mean(0).tolist(), "median": np.median(E, 0).tolist(),
                                          "max": E.max(0).tolist(),
                                          "above50": (E > 50).sum(0).tolist(), "pairs": len(curves)}
            full = [r.get("errors_full") or {} for r in records if r["set"] == set_name and r["placement"] == placement]
            for click in sorted({k for f in full for k in f}, key=int):
                vals = 1000 * np.array([f[click] for f in full if click in f])
                table[set_name][placement].setdefault("full", {})[click] = {
                    "mean": float(vals.mean()), "max": float(vals.max()), "above50": int((vals > 50).sum()),
                    "pairs": len(vals)}
    return table


def markdown(table: dict) -> str:
    lines = []
    for set_name, by in table.items():
        width = min(len(v["mean"]) for v in by.values())
        lines.append(f"**{set_name}** ({next(iter(by.values()))['pairs']} pairs): mean / median error "
                     "(x 10^-3 sqrt(area)) after 0, 1, ... clicks; worst pair in brackets")
        lines.append("")
        lines.append("| placement | " + " | ".join(str(c) for c in range(width)) + " |")
        lines.append("|---|" + "---|" * width)
        for placement in PLACEMENTS:
            if placement in by:
                v = by[placement]
                lines.append(f"| {placement} | " + " | ".join(
                    f"{m:.1f} / {d:.1f} ({x:.0f})" for m, d, x in
                    zip(v["mean"][:width], v["median"][:width], v["max"][:width], strict=True)) + " |")
        lines.append("")
        fulls = [(p, by[p]["full"]) for p in PLACEMENTS if p in by and by[p].get("full")]
        if fulls:
            lines.append("Full method (IFM) at the same clicks: mean (worst pair, pairs > 50)")
            lines.append("")
            lines.append("| placement | " + " | ".join(f"{c} clicks" for c in fulls[0][1]) + " |")
            lines.append("|---|" + "---|" * len(fulls[0][1]))
            for placement, f in fulls:
                lines.append(f"| {placement} | " + " | ".join(f"{v['mean']:.1f} ({v['max']:.0f}, {v['above50']})"
                                                          for v in f.values()) + " |")
            lines.append("")
    return "\n".join(lines)


def plot(table: dict, path: Path) -> None:
    """Mean error against clicks, one panel per set (matplotlib Figure, no backend switch)."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, LogLocator

    plain = FuncFormatter(lambda v, _: f"{v:g}")

    fig = Figure(figsize=(4.2 * len(table), 3.4), layout="constrained")
    axes = fig.subplots(1, len(table), squeeze=False)[0]
    for ax, (set_name, by) in zip(axes, table.items(), strict=True):
        for placement in PLACEMENTS:
            if placement in by:
                m = by[placement]["mean"]
                line, = ax.plot(range(len(m)), m, marker="o", ms=3, label=f"{placement}, mean")
                if "median" in by[placement] and by[placement]["pairs"] > 1:
                    ax.plot(range(len(m)), by[placement]["median"], ls="--", color=line.get_color(), lw=1,
                            label=f"{placement}, median")
        ax.set_title(f"{set_name} ({next(iter(by.values()))['pairs']} pairs)")
        ax.set_xlabel("clicks (landmark pairs placed)")
        ax.set_ylabel("geodesic error (x 0.001 sqrt(area))")
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(plain)
        low, high = ax.get_ylim()
        if high > 10 * low:  # over a decade, every minor tick's number would crowd the axis
            ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax.yaxis.set_minor_formatter(plain)  # plain numbers on the axis, not 3 x 10^1
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("sets", nargs="+")
    r.add_argument("--out", type=Path, default=Path("benchmarks/results/simulated_user.jsonl"))
    r.add_argument("--placements", default="suggested,random,fps")
    r.add_argument("--clicks", type=int, default=8)
    r.add_argument("--stage", choices=("fast", "full"), default="full")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="refiner parameter")
    r.add_argument("--warm-start", choices=("init", "previous", "candidate"), default="candidate",
                   help="PairSession.rematch's warm start (default: the product's, corrkit.rematch.WARM_START)")
    r.add_argument("--full-at", default="", help="with --stage fast: click counts at which the full method's "
                   "error is recorded too (e.g. 0,3)")
    r.add_argument("--config", default="default", help="label of this configuration in the records")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--limit", type=int)
    r.add_argument("--stride", type=int, help="every STRIDE-th pair of each set (a cut-down run over the whole set)")
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--decay", type=float, help="study only: corrkit.constraints.WEIGHT_DECAY for this run")
    r.add_argument("--only", default="", help="comma-separated pair names (e.g. 083-087,cat_lion): only these")
    r.add_argument("--no-landmark-rank", action="store_true", help="study only: the hypothesis search ranks "
                   "without its landmark term (corrkit.hypotheses.LANDMARK_WEIGHT = 0, no margin), as before")
    r.add_argument("--suggest-radius", type=float, help="study only: the suggestions' length scale "
                   "(corrkit.suggest.RADIUS, sqrt(area) units) for this run")
    p = sub.add_parser("report")
    p.add_argument("records", type=Path)
    p.add_argument("--config", help="the records' label; several, comma-separated: later ones replace earlier "
                   "ones' records of the same placement")
    p.add_argument("--plot", type=Path)
    p.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if args.command == "run":
        from corrkit.threads import set_thread_budget

        set_thread_budget(args.threads)
        if args.decay is not None:
            import corrkit.constraints

            corrkit.constraints.WEIGHT_DECAY = args.decay
        if args.no_landmark_rank:
            import corrkit.hypotheses

            corrkit.hypotheses.LANDMARK_WEIGHT = 0.0
        if args.suggest_radius is not None:
            import functools

            import corrkit.suggest

            corrkit.suggest.suggest_landmarks = functools.partial(corrkit.suggest.suggest_landmarks,
                                                                  radius=args.suggest_radius)
        params = dict(item.split("=", 1) for item in args.set)
        run(args.sets, args.out, args.placements.split(","), args.clicks, args.stage, params, args.seed,
            args.warm_start, args.config, args.limit, tuple(int(c) for c in args.full_at.split(",") if c),
            args.stride, {n for n in args.only.split(",") if n} or None)
        return 0
    table = summary(load_records(args.records, args.config))
    print(markdown(table))
    if args.plot:
        plot(table, args.plot)
    if args.json:
        args.json.write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
