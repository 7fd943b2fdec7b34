"""Issue 16: the product's search with the twist re-ranking on the 120 training pairs (training only).

Runs corrkit.hypotheses.search_hypotheses with its defaults (the twist re-ranking on, as in the
product) and with ``TWIST_WEIGHT = 0`` (the search before it), and prints per pair the coarse error
of each selection (every 5th ground-truth line, the errors of results/auto_flip_scores.jsonl,
matched by candidate and checked by the embedding residual) and the search's time. A final line:
mean, pairs above 50, repaired and broken. One JSON line per pair; resumable.

    python benchmarks/auto_twist_check.py OUT.jsonl [--limit N]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, load_shape, open_resumable, subject
from auto_local_scores import VARIANT, study_pairs

import corrkit.hypotheses as hy
from corrkit.threads import blas_threads, set_thread_budget


def summary(path: str) -> str:
    """Mean coarse error, pairs above 50, repaired and broken, with the twist against without."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    e0 = np.array([r["off"]["e"] for r in recs])
    e1 = np.array([r["on"]["e"] for r in recs])
    rep, brk = (e0 > 0.05) & (e1 <= 0.05), (e0 <= 0.05) & (e1 > 0.05)
    ch = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}->{b * 1e3:.0f}"
          for r, a, b in zip(recs, e0, e1, strict=True) if abs(a - b) > 0.003]
    t = np.array([r["on"]["twist_s"] for r in recs])
    return (f"{len(recs)} pairs ({sum(r['cross'] for r in recs)} across subjects): without the twist mean "
            f"{e0.mean() * 1e3:.1f}, > 50: {int((e0 > 0.05).sum())}; with it mean {e1.mean() * 1e3:.1f}, > 50: "
            f"{int((e1 > 0.05).sum())} (+{int(rep.sum())} −{int(brk.sum())}); twist stage median {np.median(t):.2f} s; "
            f"changes above 3: {'; '.join(ch)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--summary", action="store_true")
    args = ap.parse_args()
    if args.summary:
        print(summary(args.out))
        return
    set_thread_budget(1)
    old = {tuple(r["pair"]): r for r in map(json.loads, open(RESULTS / "auto_flip_scores.jsonl")) if r}
    pairs = study_pairs(args.limit)
    done, out = open_resumable(args.out)
    weight = hy.TWIST_WEIGHT
    for n, (i, j) in enumerate(pairs):
        if (i, j) in done:
            continue
        M, N = load_shape(i), load_shape(j)
        rec = {"pair": [i, j], "cross": subject(i) != subject(j)}
        o = old[(i, j)]["candidates"]
        with blas_threads(1):
            fit = hy.DescriptorFit.build(M, N)
            for name, w in (("off", 0.0), ("on", weight)):
                hy.TWIST_WEIGHT = w
                t0 = time.perf_counter()
                best, cands, timings = hy.search_hypotheses(M, N, fit, VARIANT)
                secs = time.perf_counter() - t0
                assert all(abs(c.scores["embedding"] - x["embedding"]) < 1e-6 * x["embedding"]
                           for c, x in zip(cands, o, strict=True))
                rec[name] = {"label": cands[best].label, "e": o[best]["e"], "seconds": secs,
                             "twist_s": timings.get("twist", 0.0)}
        hy.TWIST_WEIGHT = weight
        out.write(json.dumps(rec) + "\n")
        out.flush()
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} off {rec['off']['e'] * 1e3:.0f} on {rec['on']['e'] * 1e3:.0f} "
              f"(twist {rec['on']['twist_s']:.2f}s)", file=sys.stderr, flush=True)
    print(summary(args.out))


if __name__ == "__main__":
    main()
