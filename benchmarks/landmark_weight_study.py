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
from correction_common import load_pair, pair_set, select  # noqa: E402
from ifm_common import recorded_keys  # noqa: E402


def run(set_name: str, configs: list[str], out: Path, limit: int | None, stride: int | None = None) -> None:
    from corrkit.bench import parse_method, run_method
    from corrkit.pipeline import initial_map

    done = recorded_keys(out, lambda r: (r["set"], r["pair"], r["config"]))
    out.parent.mkdir(parents=True, exist_ok=True)
    for spec in select(pair_set(set_name), stride, limit):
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


def baseline_means(bench_json: Path, setting: str = "landmarks", method: str = "ifm") -> dict[str, float]:
    """``{"080-081": mean error}`` of ``method`` in ``setting`` from a ``corrkit bench --json`` file."""
    d = json.loads(bench_json.read_text())
    out = {}
    for rec in d["per_pair"]:
        name = f"{int(rec['source'][-3:]):03d}-{int(rec['target'][-3:]):03d}"
        m = rec["settings"].get(setting, {}).get("methods", {}).get(method)
        if m is not None:
            out[name] = float(m["mean"])
    return out


def report(path: Path, baseline: Path | None = None) -> str:
    """The markdown table of the records; with ``baseline`` (a bench JSON) its IFM mean on the same pairs too."""
    recs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    by: dict = {}
    for r in recs:
        by.setdefault((r["set"], r["config"]), []).append(r)
    base = baseline_means(baseline) if baseline else {}
    lines = ["| set | configuration | pairs | mean | median | > 50 | all landmarks hold | median s |"
             + (" baseline mean, same pairs |" if base else ""),
             "|---|---|---|---|---|---|---|---|" + ("---|" if base else "")]
    for (set_name, config), rs in by.items():
        e = 1000 * np.array([r["mean"] for r in rs])
        held = sum(r["landmarks_hold"] for r in rs)
        secs = np.median([r["seconds"] for r in rs])
        row = (f"| {set_name} | `{config}` | {len(rs)} | {e.mean():.1f} | {np.median(e):.1f} | "
               f"{(e > 50).sum()} | {held}/{len(rs)} | {secs:.1f} |")
        if base:
            b = [base[r["pair"]] for r in rs if r["pair"] in base]
            row += f" {1000 * np.mean(b):.1f} ({len(b)}) |" if b else " – |"
        lines.append(row)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("set")
    r.add_argument("--configs", required=True)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--limit", type=int)
    r.add_argument("--stride", type=int, help="every STRIDE-th pair of the set (a cut-down run over the whole set)")
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--decay", type=float, help="study only: corrkit.constraints.WEIGHT_DECAY for this run")
    p = sub.add_parser("report")
    p.add_argument("records", type=Path)
    p.add_argument("--baseline", type=Path, help="a corrkit bench --json file: its IFM landmark mean on the same pairs")
    args = ap.parse_args(argv)
    if args.command == "run":
        from corrkit.threads import set_thread_budget

        set_thread_budget(args.threads)
        if args.decay is not None:
            import corrkit.constraints

            corrkit.constraints.WEIGHT_DECAY = args.decay
        run(args.set, [c for c in args.configs.split(",") if c], args.out, args.limit, args.stride)
    else:
        print(report(args.records, args.baseline))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
