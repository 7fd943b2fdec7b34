"""Issue 16: the 190 FAUST_r test pairs in the automatic setting, with and without the hypothesis search.

The same stages as ``corrkit bench --test-split --settings auto`` (corrkit.bench: one eigensolve, the
source's geodesics, the registry refiners, :func:`corrkit.bench.score_map`), but both initialiser
configurations (``search=off`` and the default ``search=auto``, which searches without landmarks) run
on the same loaded shapes and eigenbases, and each pair is appended to a JSON-lines file as soon as it
is done, so that a run cut short still leaves its results (re-running skips the pairs already there).

    python benchmarks/auto_bench_test.py OUT.jsonl [--part 0 --parts 2] [--methods init,zoomout:samples=500,...]

Pairs come in a fixed order: the 45 among shapes 80-89 first (the issue's subset), then the 45 among
90-99, then the 100 across the two groups; ``--part i --parts n`` takes every n-th pair from i.
No parameter is chosen here: the defaults were chosen on training shapes 0-79 (docs/studies/auto_search.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from corrkit.bench import GeodesicCache, _eigenpairs_needed, parse_methods, run_method, score_map
from corrkit.datasets import load_dataset
from corrkit.pipeline import initial_map
from corrkit.registry import registry
from corrkit.threads import blas_threads, set_thread_budget

GROUPS = {"all": lambda i, j: True, "within80": lambda i, j: j < 90, "within90": lambda i, j: i >= 90,
          "across": lambda i, j: i < 90 <= j}
CONFIGS = {"off": {"search": "off"}, "search": {}}  # {} = the default (search=auto: on without landmarks)


def test_pairs() -> list[tuple[int, int]]:
    """The 190 test pairs (i < j among 80-99), in the order of the module docstring."""
    within_a = [(i, j) for i in range(80, 90) for j in range(i + 1, 90)]
    within_b = [(i, j) for i in range(90, 100) for j in range(i + 1, 100)]
    across = [(i, j) for i in range(80, 90) for j in range(90, 100)]
    return within_a + within_b + across


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--methods", default="init,zoomout:samples=500,ifm:samples=500")
    ap.add_argument("--part", type=int, default=0)
    ap.add_argument("--parts", type=int, default=1)
    ap.add_argument("--group", choices=sorted(GROUPS), default="all",
                    help="only the pairs within 80-89, within 90-99, or across the two groups")
    ap.add_argument("--skip", nargs="*", default=[], help="JSON-lines files whose pairs are done already")
    ap.add_argument("--configs", default="off,search", help="which configurations to run (comma-separated)")
    ap.add_argument("--only", help="only these pairs, e.g. 80-93,85-91 (or a file with one pair a line)")
    args = ap.parse_args()
    configs = {c: CONFIGS[c] for c in args.configs.split(",")}
    set_thread_budget(1)
    data = load_dataset("faust_r")
    methods = parse_methods(args.methods)
    pairs = [p for p in test_pairs() if GROUPS[args.group](*p)][args.part :: args.parts]
    if args.only:
        text = Path(args.only).read_text() if Path(args.only).exists() else args.only.replace(",", " ")
        wanted = {tuple(int(a) for a in tok.split("-")) for tok in text.split()}
        pairs = [p for p in pairs if p in wanted]
    out_path = Path(args.out)
    done = set()
    for path in [out_path, *map(Path, args.skip)]:
        if path.exists():
            done |= {(r["pair"][0], r["pair"][1]) for r in map(json.loads, path.read_text().splitlines()) if r}
    ispec = registry().get("initialiser", "fmap")
    ivals = {c: ispec.resolve(p) for c, p in configs.items()}
    k = max(_eigenpairs_needed(ispec, v, methods) for v in ivals.values())
    geodesics = GeodesicCache()
    with open(out_path, "a") as out:
        for n, (i, j) in enumerate(pairs, 1):
            if (i, j) in done:
                continue
            t0 = time.perf_counter()
            src, tgt = f"tr_reg_{i:03d}", f"tr_reg_{j:03d}"
            source, target = data.load(src), data.load(tgt)
            with blas_threads(1):
                for s in (source, target):
                    s.eigenbasis(k)
                gs, gt = data.ground_truth(src, tgt, shapes=(source, target))
                gt_sym = data.vts(tgt, symmetric=True, shape=target)
                D = geodesics.get(source)
                rec = {"pair": [i, j], "cross": (i < 90) != (j < 90), "settings": {}}
                for config in configs:
                    t = time.perf_counter()
                    init = initial_map(source, target, None, "fmap", ivals[config])
                    block = {"initial_map": time.perf_counter() - t, "timings": init.info.get("timings"),
                             "methods": {}}
                    if "search" in init.info:
                        block["search"] = init.info["search"]
                    for m in methods:
                        p2p, secs, _ = run_method(m, source, target, init)
                        scores = score_map(p2p, source, target, gs, gt, D, gt_sym)
                        scores.pop("errors")
                        scores["refinement"] = secs
                        block["methods"][m.label] = scores
                    rec["settings"][config] = block
            out.write(json.dumps(rec) + "\n")
            out.flush()
            line = "; ".join(c + " " + " ".join(f"{lab}={v['mean'] * 1e3:.0f}" for lab, v in b["methods"].items())
                             for c, b in rec["settings"].items())
            sel = rec["settings"].get("search", {}).get("search", {}).get("label", "-")
            print(f"[{n}/{len(pairs)}] {i}-{j} {line} (selected {sel}; {time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
