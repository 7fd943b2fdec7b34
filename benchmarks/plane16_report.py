"""Tables of round 16 (plane16): the keep-start test replayed from ``plane16_scores.py`` outputs.

For a raw run (keep-start and the band re-match off, ``--raw`` in the scores), the product's result is
``boundary(keep(start, ifm))`` and is replayed exactly; a variant's keep test is the product's gap test
OR its own condition. For a product run (fitting data), a record whose keep-start fired is left as it
is, and a variant that fires elsewhere is charged the start's error without the band step (its
``boundary(start)`` was not computed). Also prints IFM's change against the start by start quality,
and the error profile by distance to the cut.

    python benchmarks/plane16_report.py benchmarks/results/plane16/fit_*_scores.jsonl
    python benchmarks/plane16_report.py benchmarks/results/plane16/fresh_seed8_scores.jsonl --min-landmarks 2
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

GAP = 0.03  # corrkit.partial_refine.KEEP_START_GAP


def dist(r: dict, name: str) -> float:
    return r[f"{name}_scores"]["distortion_product"]


def product_keeps(r: dict) -> bool:
    return dist(r, "ifm") - dist(r, "start") > GAP


VARIANTS = {
    "distortion ratio > 1.7": lambda r: dist(r, "ifm") > 1.7 * dist(r, "start"),
    "area over 0.1 grows > 0.005": lambda r: r["ifm_scores"]["area_0.1"] - r["start_scores"]["area_0.1"] > 0.005,
}


def result(r: dict, fire: bool) -> float:
    """The error of the replayed answer (module docstring)."""
    if r.get("raw"):
        keep = product_keeps(r) or fire
        return r["start_boundary_error"] if keep else r["ifm_boundary_error"]
    if r["kept_in_run"]:
        return r["ifm_error"]
    return r["start_error"] if fire else r["ifm_error"]


def table(rows: list[dict]) -> None:
    base = np.array([result(r, False) for r in rows])
    print(f"\n{len(rows)} cuts; product {1000 * base.mean():.1f}")
    print("| variant | mean | change | fired (beyond the product) | better / worse (> 0.5) | largest loss |")
    print("|---|---|---|---|---|---|")
    for name, cond in VARIANTS.items():
        v = np.array([result(r, cond(r)) for r in rows])
        d = 1000 * (v - base)
        print(f"| {name} | {1000 * v.mean():.1f} | {100 * (v.mean() / base.mean() - 1):+.1f} % | "
              f"{int((np.abs(d) > 1e-9).sum())} | {(d < -0.5).sum()} / {(d > 0.5).sum()} | {max(d.max(), 0):+.1f} |")
    if all(r.get("raw") for r in rows):  # a raw run: IFM's result always, and the better of the two
        for name, v in (("keep-start off", [r["ifm_boundary_error"] for r in rows]),
                        ("a perfect keep-start (oracle)",
                         [min(r["ifm_boundary_error"], r["start_boundary_error"]) for r in rows])):
            v = np.array(v)
            d = 1000 * (v - base)
            print(f"| {name} | {1000 * v.mean():.1f} | {100 * (v.mean() / base.mean() - 1):+.1f} % | – | "
                  f"{(d < -0.5).sum()} / {(d > 0.5).sum()} | {max(d.max(), 0):+.1f} |")


def by_start(rows: list[dict]) -> None:
    raw = [r for r in rows if not r["kept_in_run"]]
    se = np.array([1000 * r["start_error"] for r in raw])
    d = np.array([1000 * (r["ifm_error"] - r["start_error"]) for r in raw])
    gap = np.array([dist(r, "ifm") - dist(r, "start") for r in raw])
    print("\n| start error | cuts | IFM - start (mean) | worse by > 5 | better by > 5 "
          "| distortion rise (10 / 50 / 90 %) |")
    print("|---|---|---|---|---|---|")
    for lo, hi in ((0, 25), (25, 35), (35, 50), (50, 80), (80, 1e9)):
        m = (se >= lo) & (se < hi)
        if m.any():
            q = np.quantile(gap[m], [0.1, 0.5, 0.9])
            print(f"| {lo}–{hi if hi < 1e9 else ''} | {m.sum()} | {d[m].mean():+.1f} | {(d[m] > 5).sum()} | "
                  f"{(d[m] < -5).sum()} | {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f} |")
    worse, better = d > 5, d < -5
    if worse.any() and better.any():
        print(f"distortion rise: made worse {gap[worse].min():.4f}-{gap[worse].max():.4f}, "
              f"made better {gap[better].min():.4f}-{gap[better].max():.4f} (gap {GAP})")


def profile(rows: list[dict]) -> None:
    raw = [r for r in rows if r.get("ifm_profile")]
    if not raw:
        return
    from plane16_scores import BANDS

    print("\n| distance to the cut (√area) | area share | product result's error | start's error (band step too) |")
    print("|---|---|---|---|")
    for b in range(len(BANDS) - 1):
        share = np.mean([r["ifm_profile"][b][1] for r in raw])
        e = [r["ifm_profile"][b][0] for r in raw if r["ifm_profile"][b][0] is not None]
        s = [r["start_profile"][b][0] for r in raw if r["start_profile"][b][0] is not None]
        hi = "" if not np.isfinite(BANDS[b + 1]) else f"{BANDS[b + 1]:.2f}"
        print(f"| {BANDS[b]:.2f}–{hi} | {share:.2f} | {1000 * np.mean(e):.1f} | {1000 * np.mean(s):.1f} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scores", nargs="+")
    ap.add_argument("--min-landmarks", type=int, default=2)
    args = ap.parse_args(argv)
    rows = [json.loads(line) for p in args.scores for line in Path(p).read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["landmarks"] >= args.min_landmarks]
    table(rows)
    for lm in sorted({r["landmarks"] for r in rows}):
        sub = [r for r in rows if r["landmarks"] == lm]
        print(f"\n{lm} landmarks:", end="")
        table(sub)
    by_start(rows)
    profile(rows)


if __name__ == "__main__":
    main()
