"""Landmark weight study: every refiner with 5 landmarks at several ``landmark_weight`` values.

For each pair of a set, the 5-landmark initial map (the benchmark's landmarks, FAUST_r ``.vts``
rows 1, 4537, 307, 3, 783) is computed once and every configuration refines an identical copy.
Each configuration is ``refiner:key=value:...`` (as ``corrkit bench --methods``). Records: one
JSON line per (pair, configuration) with the mean error, whether every landmark holds, the
landmark residuals and the refinement seconds; an interrupted run resumes.

    python benchmarks/landmark_weight_study.py run train --configs "ifm:landmark_weight=0,ifm:landmark_weight=30" \\
        --out benchmarks/results/landmark_weight_train.jsonl
    python benchmarks/landmark_weight_study.py report benchmarks/results/landmark_weight_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import load_pair, pair_set  # noqa: E402


def run(set_name: str, configs: list[str], out: Path, limit: int | None) -> None:
    from corrkit.bench import parse_method, run_method
    from corrkit.pipeline import initial_map

    done = set()
    if out.exists():
        done = {(r["set"], r["pair"], r["config"]) for r in map(json.loads, out.read_text().splitlines()) if r}
    out.parent.mkdir(parents=True, exist_ok=True)
    specs = pair_set(set_name)[:limit] if limit else pair_set(set_name)
    for spec in specs:
        name = f"{spec[0]:03d}-{spec[1]:03d}"
        todo = [c for c in configs if (set_name, name, c) not in done]
        if not todo:
            continue
        p = load_pair(spec)
        init = initial_map(p.source, p.target, p.landmarks)
        line = []
        for config in todo:
            method = parse_method(config)
            t = time.perf_counter()
            p2p, _, _ = run_method(method, p.source, p.target, init)
            secs = time.perf_counter() - t
            holds = bool(np.all(p2p[p.landmarks[:, 1]] == p.landmarks[:, 0]))
            rec = {"set": set_name, "pair": name, "config": config, "mean": p.mean_error(p2p), "landmarks_hold": holds,
                   "seconds": secs}
            with out.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            line.append(f"{config} {1000 * rec['mean']:.1f}{'' if holds else ' (PIN FAILED)'}")
        print(f"{set_name} {name}: " + "; ".join(line), flush=True)


def report(path: Path) -> str:
    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    by: dict = {}
    for r in recs:
        by.setdefault((r["set"], r["config"]), []).append(r)
    lines = ["| set | configuration | pairs | mean | median | > 50 | all landmarks hold | median s |",
             "|---|---|---|---|---|---|---|---|"]
    for (set_name, config), rs in by.items():
        e = 1000 * np.array([r["mean"] for r in rs])
        held = sum(r["landmarks_hold"] for r in rs)
        secs = np.median([r["seconds"] for r in rs])
        lines.append(f"| {set_name} | `{config}` | {len(rs)} | {e.mean():.1f} | {np.median(e):.1f} | "
                     f"{(e > 50).sum()} | {held}/{len(rs)} | {secs:.1f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("set")
    r.add_argument("--configs", required=True)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--limit", type=int)
    r.add_argument("--threads", type=int, default=1)
    p = sub.add_parser("report")
    p.add_argument("records", type=Path)
    args = ap.parse_args(argv)
    if args.command == "run":
        from corrkit.threads import set_thread_budget

        set_thread_budget(args.threads)
        run(args.set, [c for c in args.configs.split(",") if c], args.out, args.limit)
    else:
        print(report(args.records))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
