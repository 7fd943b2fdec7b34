"""Why can one exact landmark make a good map worse? One random click, pipeline parts switched off (study only).

On training pairs (FAUST_r 0-79), from the automatic map (no landmarks), place ONE landmark at a
random target vertex (its true match from the ground truth, as ``simulated_user.py``) and
re-match with the fast stage (IFM*) in variants that each switch off one way the landmark enters:

- ``default``: the product (initial map re-fitted with the landmark, search with its landmark
  ranking, IFM* steered by the landmark's geodesic features and pinned);
  (each pair also gets the product's first suggestion on the click-0 map as one more landmark,
  flagged ``suggested`` and left out of the random rows of the report);
- ``previous``: the initial map is the click-0 result's functional map (``warm_start="previous"``),
  so the landmark enters only the refiner;
- ``no_steer``: refiner ``landmark_weight=0`` (pinned, not steered);
- ``search_off``: initialiser ``search="off"`` (the plain landmark fit, no hypothesis search).

Per landmark it records the error after each variant, the landmark's residual (how far the map
put it before pinning), the click-0 error at that vertex and whether its ground-truth row is
flagged as doubtful (``gt_flags.py``'s records when present). One JSON line per pair::

    python benchmarks/suggest_onelandmark.py run --pairs train_intra --landmarks 8 \\
        --out benchmarks/results/suggest_onelandmark_train.jsonl
    python benchmarks/suggest_onelandmark.py report benchmarks/results/suggest_onelandmark_train.jsonl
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

VARIANTS = {
    "default": ({}, {}, "init"),
    "previous": ({}, {}, "previous"),
    "no_steer": ({}, {"landmark_weight": 0.0}, "init"),
    "search_off": ({"search": "off"}, {}, "init"),
}


def run_pair(spec, n_landmarks: int, variants: list[str], seed: int) -> dict:
    """One pair: the click-0 error and, per random landmark, the error of every variant."""
    from corrkit.rematch import PairSession

    pair = load_pair(spec)
    sessions = {}
    for v in variants:
        init_p, ref_p, _ = VARIANTS[v]
        s = PairSession(pair.source, pair.target, init_params=init_p or None, refine_params=ref_p or None)
        s.prepare(confidence=False)
        sessions[v] = s
    start = list(sessions["default"].rematch(None))[-1]
    e0 = pair.mean_error(start.p2p)
    verts, err0 = pair.vertex_errors(start.p2p)
    err_at = dict(zip(verts.tolist(), err0.tolist(), strict=True))
    rng = np.random.default_rng(seed + sum(map(ord, pair.name)))
    rows = []
    # the random vertices, then the product's first suggestion on the click-0 map
    clicks = [int(rng.integers(pair.target.n_vertices)) for _ in range(n_landmarks)]
    clicks.append(int(sessions["default"].suggestions(start, 1)[0]))
    for c, j in enumerate(clicks):
        src, tgt = pair.true_match(j)
        row = {"j": j, "src": src, "tgt": tgt, "err_here": err_at.get(tgt), "suggested": c == n_landmarks}
        for v in variants:
            s = sessions[v]
            s.previous = start
            r = list(s.rematch(np.array([(src, tgt)]), warm_start=VARIANTS[v][2]))[-1]
            row[v] = pair.mean_error(r.p2p)
            if v == "default":
                res = r.residuals
                row["residual"] = None if res is None else float(np.asarray(res)[0])
                row["init_error"] = None if r.init.p2p is None else pair.mean_error(r.init.p2p)
                row["search_label"] = (r.init.info.get("search") or {}).get("label")
        rows.append(row)
    return {"pair": pair.name, "kind": "intra" if tuple(spec) in TRAIN_INTRA else "inter", "error0": e0,
            "search_label0": (start.init.info.get("search") or {}).get("label"),
            "init_error0": pair.mean_error(start.init.p2p), "landmarks": rows}


def report(path: Path) -> str:
    """Mean error after one random landmark per variant, and how often it got worse than click 0."""
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    variants = [v for v in VARIANTS if all(v in row for r in recs for row in r["landmarks"])]
    lines = ["| pairs | landmarks | click 0 | " + " | ".join(variants) + " |",
             "|---|---|---|" + "---|" * len(variants)]
    for kind in ("intra", "inter", "all"):
        sel = [r for r in recs if kind == "all" or r["kind"] == kind]
        if not sel:
            continue
        e0 = np.array([r["error0"] for r in sel for row in r["landmarks"] if not row.get("suggested")])
        cells = []
        for v in variants:
            e = np.array([row[v] for r in sel for row in r["landmarks"] if not row.get("suggested")])
            worse = 100 * (e > e0 + 5e-4).mean()  # worse by more than 0.5e-3
            cells.append(f"{1000 * e.mean():.1f} / {1000 * np.median(e):.1f} (worse {worse:.0f} %)")
        lines.append(f"| {kind} ({len(sel)}) | {len(e0)} | {1000 * e0.mean():.1f} / {1000 * np.median(e0):.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--pairs", default="train_intra", choices=("train_intra", "train_inter"))
    r.add_argument("--landmarks", type=int, default=8)
    r.add_argument("--variants", default=",".join(VARIANTS))
    r.add_argument("--seed", type=int, default=100)
    r.add_argument("--limit", type=int)
    r.add_argument("--out", type=Path, default=Path("benchmarks/results/suggest_onelandmark_train.jsonl"))
    p = sub.add_parser("report")
    p.add_argument("records", type=Path)
    args = ap.parse_args(argv)
    if args.command == "report":
        print(report(args.records))
        return 0
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    variants = args.variants.split(",")
    if "default" not in variants:
        variants.insert(0, "default")
    done = set()
    if args.out.exists():
        done = {json.loads(x)["pair"] for x in args.out.read_text().splitlines() if x.strip()}
    pairs = TRAIN_INTRA if args.pairs == "train_intra" else TRAIN_INTER
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for spec in pairs[:args.limit]:
        if f"{spec[0]:03d}-{spec[1]:03d}" in done:
            continue
        t = time.perf_counter()
        rec = run_pair(spec, args.landmarks, variants, args.seed)
        with args.out.open("a") as f:
            f.write(json.dumps(rec) + "\n")
        cells = " ".join(f"{v} {1000 * np.mean([row[v] for row in rec['landmarks']]):.1f}" for v in variants)
        print(f"{rec['pair']} ({time.perf_counter() - t:.0f} s): click0 {1000 * rec['error0']:.1f}; {cells}",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
