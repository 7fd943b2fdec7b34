"""Does offering the previous map to the search stop one exact landmark from flipping a good map?

Study of ``PairSession.rematch(warm_start="candidate")`` (the previous result's functional map as
one more candidate of the hypothesis search) against ``"init"`` (re-fit) and ``"previous"``
(start from the previous map) on FRESH FAUST_r training pairs (0-79, none of the pairs of
``correction_common.TRAIN_PAIRS`` that docs/studies/sugg10.md used). Two protocols:

- ``onelandmark``: from the automatic map, ONE exact landmark (its true match from the ground
  truth) at a random target vertex, several per pair, plus the product's first suggestion;
  re-match with the fast stage (IFM*) per variant (``suggest_onelandmark.run_pair``);
- ``clicks``: the simulated user's 3 suggested clicks (``simulated_user.run_pair``, fast stage)
  per warm start.

The report counts flips (error > 50 after the click(s) on a start < 50, 1e-3 sqrt(area)) and the
means; ``rule_b`` is computed from the records: "previous" when the landmark's residual under the
previous map (for an exact landmark: the click-0 error at its vertex) is below 0.05 sqrt(area),
else "init" (and ``rule_ab``: else "candidate")::

    python benchmarks/rematch_candidate.py onelandmark --out benchmarks/results/rematch_candidate_one.jsonl
    python benchmarks/rematch_candidate.py clicks --warm init,candidate,previous \\
        --out benchmarks/results/rematch_candidate_clicks.jsonl
    python benchmarks/rematch_candidate.py clicks --pairs bad_start \\
        --out benchmarks/results/rematch_candidate_badstart.jsonl
    python benchmarks/rematch_candidate.py latency     # seconds per fast re-match, init vs candidate
    python benchmarks/rematch_candidate.py report benchmarks/results/rematch_candidate_one.jsonl \\
        benchmarks/results/rematch_candidate_clicks.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import suggest_onelandmark  # noqa: E402
from correction_common import TRAIN_PAIRS, load_pair  # noqa: E402

#: Fresh training pairs: same subject (FAUST_r: subject = index // 10) and cross subject.
FRESH_INTRA = [(1, 4), (12, 15), (23, 28), (34, 36), (51, 57)]
FRESH_INTER = [(3, 25), (14, 47), (31, 66), (53, 79), (42, 18)]
FRESH = FRESH_INTRA + FRESH_INTER
#: Training pairs whose automatic map was wrong (> 50) in docs/studies/auto10's records
#: (benchmarks/results/auto10/auto_conf_fresh11.jsonl): can the re-fit still fix them with "candidate"?
BAD_START = [(1, 46), (9, 44), (49, 60), (6, 72), (3, 45), (0, 37)]
SETS = {"fresh": FRESH, "bad_start": BAD_START}
assert not (set(FRESH) | set(BAD_START)) & set(TRAIN_PAIRS)
WARM = ("init", "candidate", "previous")
FLIP = 0.05  # an error above this after the click(s), on a start below it, is a flip
AGREE = 0.05  # rule B: the previous map is kept when the landmark's residual under it is below this


def _name(spec) -> str:
    return f"{spec[0]:03d}-{spec[1]:03d}"


def _kind(spec) -> str:
    return "intra" if spec[0] // 10 == spec[1] // 10 else "inter"


def _done(path: Path) -> set[str]:
    return {json.loads(x)["pair"] for x in path.read_text().splitlines() if x.strip()} if path.exists() else set()


def run_onelandmark(out: Path, landmarks: int, seed: int) -> None:
    """One record per fresh pair: suggest_onelandmark's rows with the three warm starts."""
    suggest_onelandmark.VARIANTS.update({"init": ({}, {}, "init"), "candidate": ({}, {}, "candidate"),
                                         "previous": ({}, {}, "previous")})
    done = _done(out)
    for spec in FRESH:
        if _name(spec) in done:
            continue
        t = time.perf_counter()
        rec = suggest_onelandmark.run_pair(spec, landmarks, ["default", "candidate", "previous"], seed)
        rec["kind"] = _kind(spec)
        with out.open("a") as f:
            f.write(json.dumps(rec) + "\n")
        cells = " ".join(f"{v} {1000 * np.mean([r[v] for r in rec['landmarks']]):.1f}"
                         for v in ("default", "candidate", "previous"))
        print(f"{rec['pair']} ({time.perf_counter() - t:.0f} s): click0 {1000 * rec['error0']:.1f}; {cells}",
              flush=True)


def run_clicks(out: Path, clicks: int, seed: int, warm: list[str], pairs: str = "fresh") -> None:
    """One record per fresh pair: the error after 0..clicks suggested clicks, per warm start."""
    import simulated_user

    done = _done(out)
    for spec in SETS[pairs]:
        if _name(spec) in done:
            continue
        pair = load_pair(spec)
        t = time.perf_counter()
        rec = {"pair": pair.name, "kind": _kind(spec), "set": pairs}
        for w in warm:
            (r,) = simulated_user.run_pair(pair, ["suggested"], clicks, "fast", {}, seed, w)
            rec[w] = r["errors"]
        with out.open("a") as f:
            f.write(json.dumps(rec) + "\n")
        print(f"{rec['pair']} ({time.perf_counter() - t:.0f} s): "
              + "; ".join(f"{w} " + " ".join(f"{1000 * e:.1f}" for e in rec[w]) for w in warm), flush=True)


def run_latency(spec, edits: int, seed: int) -> None:
    """Seconds of one fast re-match per warm start (medians over ``edits`` single landmarks, alternating order)."""
    from corrkit.rematch import PairSession

    pair = load_pair(spec)
    session = PairSession(pair.source, pair.target)
    session.prepare()
    (start,) = session.rematch(None)
    rng = np.random.default_rng(seed)
    seconds: dict[str, list] = {"init": [], "candidate": []}
    for i in range(edits):
        src, tgt = pair.true_match(int(rng.integers(pair.target.n_vertices)))
        for warm in ("init", "candidate") if i % 2 else ("candidate", "init"):
            session.previous = start
            t = time.perf_counter()
            (r,) = session.rematch(np.array([(src, tgt)]), warm_start=warm)
            seconds[warm].append((time.perf_counter() - t, r.timings["initial_map"]))
    for warm, v in seconds.items():
        total, init = np.median(np.array(v), axis=0)
        print(f"{pair.name} ({pair.target.n_vertices} vertices) {warm}: median {total:.3f} s per re-match, "
              f"initial map {init:.3f} s", flush=True)


def _stats(e0: np.ndarray, e: np.ndarray) -> str:
    flips = int(((e0 < FLIP) & (e > FLIP)).sum())
    return f"{1000 * e.mean():.1f} / {1000 * np.median(e):.1f}, flips {flips}"


def report(paths: list[Path]) -> str:
    """Markdown tables: mean / median and flips per variant, for both protocols."""
    lines = []
    for path in paths:
        recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
        if recs and "landmarks" in recs[0]:
            cols = ["default", "candidate", "previous", "rule_b", "rule_ab"]
            lines += ["| one landmark | n | click 0 | init (product) | candidate | previous | rule B | rule A+B |",
                      "|---|---|---|---|---|---|---|---|"]
            for kind in ("intra", "inter", "all"):
                for sugg in (False, True):
                    rows = [(r, x) for r in recs if kind in ("all", r["kind"]) for x in r["landmarks"]
                            if bool(x.get("suggested")) == sugg]
                    if not rows:
                        continue
                    e0 = np.array([r["error0"] for r, _ in rows])
                    agree = np.array([(x["err_here"] if x["err_here"] is not None else 1.0) < AGREE for _, x in rows])
                    vals = {v: np.array([x[v] for _, x in rows]) for v in cols[:3]}
                    vals["rule_b"] = np.where(agree, vals["previous"], vals["default"])
                    vals["rule_ab"] = np.where(agree, vals["previous"], vals["candidate"])
                    lines.append(f"| {kind}, {'first suggestion' if sugg else 'random'} | {len(rows)} | "
                                 f"{1000 * e0.mean():.1f} | " + " | ".join(_stats(e0, vals[v]) for v in cols) + " |")
        else:
            warm = [w for w in WARM if recs and w in recs[0]]
            lines += ["", "| 3 suggested clicks | pairs | click 0 | " + " | ".join(warm) + " |",
                      "|---|---|---|" + "---|" * len(warm)]
            for kind in ("intra", "inter", "all"):
                sel = [r for r in recs if kind in ("all", r["kind"])]
                if not sel:
                    continue
                e0 = np.array([r[warm[0]][0] for r in sel])
                cells = []
                for w in warm:
                    e = np.array([r[w][-1] for r in sel])
                    # a flip at any click: above FLIP after a click on a start below it
                    flips = sum(any(a < FLIP < b for a, b in zip(r[w][:-1], r[w][1:], strict=True)) for r in sel)
                    cells.append(f"{1000 * e.mean():.1f} / {1000 * np.median(e):.1f}, flips {flips}, "
                                 f"above 50 at the end {int((e > FLIP).sum())}")
                lines.append(f"| {kind} | {len(sel)} | {1000 * e0.mean():.1f} | " + " | ".join(cells) + " |")
            lines += ["", "| mean after click 0, 1, 2, ... (all pairs) | " + " | ".join(warm) + " |",
                      "|---|" + "---|" * len(warm)]
            curves = {w: 1000 * np.array([r[w] for r in recs]).mean(axis=0) for w in warm}
            lines.append(f"| {path.name} | " + " | ".join(" ".join(f"{v:.1f}" for v in curves[w]) for w in warm)
                         + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    o = sub.add_parser("onelandmark")
    o.add_argument("--landmarks", type=int, default=6)
    o.add_argument("--seed", type=int, default=200)
    o.add_argument("--out", type=Path, default=Path("benchmarks/results/rematch_candidate_one.jsonl"))
    c = sub.add_parser("clicks")
    c.add_argument("--clicks", type=int, default=3)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--warm", default="init,candidate")
    c.add_argument("--pairs", default="fresh", choices=tuple(SETS))
    c.add_argument("--out", type=Path, default=Path("benchmarks/results/rematch_candidate_clicks.jsonl"))
    t = sub.add_parser("latency")
    t.add_argument("--edits", type=int, default=6)
    t.add_argument("--seed", type=int, default=3)
    p = sub.add_parser("report")
    p.add_argument("records", type=Path, nargs="+")
    args = ap.parse_args(argv)
    if args.command == "report":
        print(report(args.records))
        return 0
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    if args.command == "latency":
        run_latency(FRESH_INTRA[1], args.edits, args.seed)
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.command == "onelandmark":
        run_onelandmark(args.out, args.landmarks, args.seed)
    else:
        run_clicks(args.out, args.clicks, args.seed, args.warm.split(","), args.pairs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
