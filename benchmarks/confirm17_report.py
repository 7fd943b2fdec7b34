"""The pre-registered confirm17 verdict on ``ratio17_rerun.py --rerun`` outputs (round 17, issue 14).

Every variant against the product's answer (``saved``, keep-start on, ``boundary(keep(start, ifm))``):
``ratio17_rerun.py --report`` compares keep-start off with the product's keep-start off, so this table
is the one the hypothesis (geo04 with keep-start off beats the product) is judged on.

    python benchmarks/confirm17_report.py benchmarks/results/confirm17/rerun_seed14.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

#: (label, ratio given to IFM, field of the re-run record): "answer" keeps the start if the test says so,
#: "boundary" is the band step on IFM's result alone (keep-start off).
VARIANTS = [("product, keep-start on", "saved", "answer"), ("product, keep-start off", "saved", "boundary"),
            ("geo04, keep-start on", "geo04", "answer"), ("geo04, keep-start off", "geo04", "boundary")]


def table(rows: list[dict]) -> None:
    """One Markdown row per variant: mean × 1000, change against the product, better / worse, worst cut."""
    ref = 1000 * np.array([r["saved"]["answer"] for r in rows])
    lm = np.array([r["landmarks"] for r in rows])
    print(f"{len(rows)} cuts ({(lm == 2).sum()} with 2 landmarks, {(lm >= 3).sum()} with 3+)")
    print("| variant | mean | change | better / worse (> 0.5) | largest loss (cut) | cuts worse by > 10 | "
          "2 landmarks | 3+ landmarks |")
    print("|---|---|---|---|---|---|---|---|")
    for label, ratio, field in VARIANTS:
        err = 1000 * np.array([r[ratio][field] for r in rows])
        d = err - ref
        w = int(np.argmax(d))
        worst = f"{max(d[w], 0):+.1f} ({rows[w]['source']:03d} → {rows[w]['target']:03d}, {lm[w]} lm)"
        print(f"| {label} | {err.mean():.1f} | {100 * (err.mean() / ref.mean() - 1):+.1f} % | "
              f"{(d < -0.5).sum()} / {(d > 0.5).sum()} | {worst} | {(d > 10).sum()} | "
              f"{err[lm == 2].mean():.1f} | {err[lm >= 3].mean():.1f} |")


def per_cut(rows: list[dict]) -> None:
    """Cuts where geo04 with keep-start off differs from the product by more than 5."""
    for r in rows:
        p, g = 1000 * r["saved"]["answer"], 1000 * r["geo04"]["boundary"]
        if abs(g - p) > 5:
            print(f"{r['source']:03d} → {r['target']:03d} lm {r['landmarks']} truth {r['ratios']['truth']:.3f} "
                  f"product ratio {r['saved']['ratio']:.3f} geo04 {r['geo04']['ratio']:.3f} | product "
                  f"{p:.1f} (raw {1000 * r['saved']['raw']:.1f}, kept {r['saved']['kept']}) geo04 off {g:.1f} "
                  f"(raw {1000 * r['geo04']['raw']:.1f})")


if __name__ == "__main__":
    recs = [json.loads(line) for p in sys.argv[1:] for line in Path(p).read_text().splitlines() if line.strip()]
    table(recs)
    per_cut(recs)
