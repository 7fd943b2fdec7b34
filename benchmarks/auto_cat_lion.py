"""Issue 16: cat_lion in the automatic setting (no landmarks), hypothesis search off and on.

Source cat (7,207 vertices), target lion (5,000), ground truth ``lion2cat`` (approximate; loaded by
``benchmarks/correction_common.load_cat_lion``). For each initialiser configuration (``search=off``
and the default ``search=auto``, which searches without landmarks) the same shapes and eigenbases
go through the registry refiners of ``--methods`` (default: the initial map, IFM* and full IFM),
scored by :func:`corrkit.bench.score_map` (errors on the cat in units of sqrt(area)). One thread;
one JSON line per (configuration, method) appended to OUT as soon as it is done.

    python benchmarks/auto_cat_lion.py OUT.jsonl [--methods init,ifm:samples=500,ifm]

No parameter is chosen here (the defaults come from FAUST_r training shapes 0-79).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from correction_common import load_cat_lion  # noqa: E402

from corrkit.bench import _eigenpairs_needed, parse_methods, run_method, score_map  # noqa: E402
from corrkit.pipeline import initial_map  # noqa: E402
from corrkit.registry import registry  # noqa: E402
from corrkit.threads import blas_threads, set_thread_budget  # noqa: E402

CONFIGS = {"off": {"search": "off"}, "search": {}}  # {} = the default, search=auto


def main() -> None:
    """Run every configuration and method on cat_lion; print one line per result."""
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--methods", default="init,ifm:samples=500,ifm")
    args = ap.parse_args()
    set_thread_budget(1)
    pair = load_cat_lion()
    source, target = pair.source, pair.target
    methods = parse_methods(args.methods)
    ispec = registry().get("initialiser", "fmap")
    ivals = {c: ispec.resolve(p) for c, p in CONFIGS.items()}
    k = max(_eigenpairs_needed(ispec, v, methods) for v in ivals.values())
    print(f"load average at start: {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
    with blas_threads(1), open(args.out, "a") as out:
        for s in (source, target):
            s.eigenbasis(k)
        D = pair.D
        for config in CONFIGS:
            t = time.perf_counter()
            init = initial_map(source, target, None, "fmap", ivals[config])
            t_init = time.perf_counter() - t
            search = init.info.get("search")
            for m in methods:
                p2p, secs, _ = run_method(m, source, target, init)
                scores = score_map(p2p, source, target, pair.gt_source, pair.gt_target, D)
                scores.pop("errors")
                rec = {"pair": "cat_lion", "config": config, "method": m.label, "initial_map": t_init,
                       "refinement": secs, "selected": None if search is None else search["label"],
                       "load": os.getloadavg()[0], **scores}
                if search is not None and m.label == "init":
                    rec["search"] = search
                out.write(json.dumps(rec) + "\n")
                out.flush()
                print(f"{config} {m.label}: mean {scores['mean'] * 1e3:.1f} median {scores['median'] * 1e3:.1f} "
                      f"(init {t_init:.1f} s, refinement {secs:.1f} s, selected {rec['selected']})",
                      file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
