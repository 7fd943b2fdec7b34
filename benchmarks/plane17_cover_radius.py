"""The start's image cover grown by a radius in the part's edge lengths instead of edge rings (round 17, offline).

Two edge rings of the source are a length only when the part and the source are sampled alike (FAUST_r:
the part's mean edge is 1.06 x the source's). This probe grows the start's hit set by ``c`` mean edge
lengths of the part (in the source's units through the length scale of the product's ratio,
``sqrt(area(M) ratio / area(T))``; edge-graph distances) and compares the covered area share with the
truth (``plane17_ratio.py`` records, which also hold the two-ring cover), on round 16's 77 raw
training cuts. Estimates only: IFM is not run.

    python benchmarks/plane17_cover_radius.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plane15_flips as pf  # noqa: E402

TAG = "_partial_keep_start-False_partial_boundary-False"
RUNS = (("benchmarks/results/plane16/fresh_seed8_raw.jsonl", "/tmp/plane16/A"),
        ("benchmarks/results/plane16/fresh_seed9_raw.jsonl", "/tmp/plane16/B"))
RATIOS = ("benchmarks/results/plane17/ratio_cover_fit8.jsonl", "benchmarks/results/plane17/ratio_cover_seed9.jsonl")
RADII = (1.0, 1.5, 2.0, 2.5, 3.0)


def main() -> None:
    from scipy.sparse.csgraph import dijkstra

    from corrkit.map_scores import edge_graph

    est = {}
    for f in RATIOS:
        for line in Path(f).read_text().splitlines():
            e = json.loads(line)
            est[(e["source"], e["target"], e["seed"])] = e["ratios"]
    rows = []
    for path, maps in RUNS:
        for line in Path(path).read_text().splitlines():
            rec = json.loads(line)
            if rec["landmarks"] < 2:
                continue
            i, t, seed = rec["source"], rec["target"], rec["seed"]
            M, T, _, _, _ = pf.cut_pair(i, t, seed)
            start = np.load(f"{maps}/maps_plane_{i:03d}_{t:03d}_{seed}{TAG}.npz")["start"]
            h = T.mean_edge_length * np.sqrt(M.area * rec["ratio"] / T.area)
            d = dijkstra(edge_graph(M), directed=False, indices=np.unique(start), min_only=True, limit=4 * h)
            r = {"truth": est[(i, t, seed)]["truth"], "cover2": est[(i, t, seed)]["start_cover2"],
                 "edges": h / M.mean_edge_length}
            for c in RADII:
                r[c] = float(M.mass[d <= c * h].sum() / M.mass.sum())
            rows.append(r)
    truth = np.array([r["truth"] for r in rows])
    edges = np.median([r["edges"] for r in rows])
    print(f"{len(rows)} cuts; the part's mean edge over the source's: median {edges:.2f}")
    print("| cover | mean − truth | mean abs | correlation |\n|---|---|---|---|")
    for k in ("cover2", *RADII):
        v = np.array([r[k] for r in rows])
        name = "two edge rings" if k == "cover2" else f"{k} part edges"
        print(f"| {name} | {(v - truth).mean():+.3f} | {np.abs(v - truth).mean():.3f} | "
              f"{np.corrcoef(v, truth)[0, 1]:.2f} |")


if __name__ == "__main__":
    main()
