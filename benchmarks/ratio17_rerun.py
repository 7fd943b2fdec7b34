"""IFM re-run from saved plane-cut starts with the density-robust area ratio ``geo04`` (round 17).

``geo04`` (chosen offline in ``ratio17_density.py``): the share of the source's area within edge-graph
distance ``0.04 sqrt(area)`` of the vertices the start hits. This wraps ``plane17_ratio.py --rerun`` (same
records, same replay of the product's answer ``boundary(keep(start, ifm))``) with ``geo04`` added to its
ratios and estimates, and ``--report`` tables the product, ``cover2`` and ``geo04`` with keep-start on
(the product's answer) and off (``boundary(ifm)``).

    python benchmarks/ratio17_rerun.py benchmarks/results/ratio17/fresh_seed12_raw.jsonl --rerun \
        --maps /tmp/ratio17/A --tag _partial_keep_start-False_partial_boundary-False \
        --ratios saved,cover2,geo04 --out benchmarks/results/ratio17/rerun_seed12.jsonl
    python benchmarks/ratio17_rerun.py --report benchmarks/results/ratio17/rerun_seed12.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plane17_ratio as p17  # noqa: E402
from ratio17_density import distance_to  # noqa: E402

#: The radius of ``geo04`` in units of the source's sqrt(area).
GEO_RADIUS = 0.04


def geo_cover(M, land: np.ndarray, radius: float = GEO_RADIUS) -> float:
    """The share of ``M``'s area within edge-graph distance ``radius sqrt(area)`` of the vertices ``land`` hits."""
    r = radius * np.sqrt(M.area)
    d = distance_to(np.asarray(M.vertices, float), np.asarray(M.faces, np.int64), land, 1.0001 * r)
    return float(M.mass[d <= r].sum() / M.mass.sum())


_estimates = p17.estimates


def estimates(rec: dict, M, T, start: np.ndarray, ifm: np.ndarray) -> dict:
    """plane17's estimates plus ``start_geo04``, ``ifm_geo04`` (the same cover of IFM's raw result) and
    ``start_geo05`` (radius 0.05)."""
    est = _estimates(rec, M, T, start, ifm)
    est["start_geo04"] = geo_cover(M, start)
    est["ifm_geo04"] = geo_cover(M, ifm)
    est["start_geo05"] = geo_cover(M, start, 0.05)
    return est


p17.estimates = estimates
p17.RATIOS["geo04"] = lambda rec, est: (est["start_geo04"], None)
p17.RATIOS["geo05"] = lambda rec, est: (est["start_geo05"], None)  # for the next round's radius (fitting data)


def report(paths: list[str]) -> None:
    """The product, cover2 and geo04 on ``--rerun`` outputs, keep-start on (answer) and off (boundary)."""
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    truth = np.array([r["ratios"]["truth"] for r in rows])
    print(f"{len(rows)} cuts")
    print("| ratio given to IFM | abs ratio error | IFM raw | keep-start on (product's answer) | change | "
          "better / worse (> 0.5) | largest loss | keep-start off | change | largest loss | kept |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    ref_on = np.array([r["saved"]["answer"] for r in rows])
    ref_off = np.array([r["saved"]["boundary"] for r in rows])
    for n in ("saved", "cover2", "geo04", "geo05"):
        if not all(n in r for r in rows):
            continue
        on = np.array([r[n]["answer"] for r in rows])
        off = np.array([r[n]["boundary"] for r in rows])
        raw = np.array([r[n]["raw"] for r in rows])
        err = np.abs(np.array([r[n]["ratio"] for r in rows]) - truth)
        d_on, d_off = 1000 * (on - ref_on), 1000 * (off - ref_off)
        print(f"| {n} | {err.mean():.3f} | {1000 * raw.mean():.1f} | {1000 * on.mean():.1f} | "
              f"{100 * (on.mean() / ref_on.mean() - 1):+.1f} % | {(d_on < -0.5).sum()} / {(d_on > 0.5).sum()} | "
              f"{max(d_on.max(), 0):+.1f} | {1000 * off.mean():.1f} | "
              f"{100 * (off.mean() / ref_off.mean() - 1):+.1f} % | "
              f"{max(d_off.max(), 0):+.1f} | {sum(r[n]['kept'] for r in rows)} |")
    if all("geo04" in r and "cover2" in r for r in rows):
        on_g = np.array([r["geo04"]["answer"] for r in rows])
        on_c = np.array([r["cover2"]["answer"] for r in rows])
        print(f"geo04 against cover2 (keep-start on): {100 * (on_g.mean() / on_c.mean() - 1):+.1f} %")
    lm = np.array([r["landmarks"] for r in rows])
    for k in sorted(set(lm)):
        s = lm == k
        print(f"landmarks {k} ({s.sum()} cuts): " + ", ".join(
            f"{n} {1000 * np.mean([r[n]['answer'] for r, t in zip(rows, s, strict=True) if t]):.1f}"
            for n in ("saved", "cover2", "geo04") if all(n in r for r in rows)))


if __name__ == "__main__":
    if "--report" in sys.argv:
        report([a for a in sys.argv[1:] if a != "--report"])
    else:
        p17.main()
