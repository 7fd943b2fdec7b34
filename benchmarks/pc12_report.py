"""The tables of pc12's studies, recorded on docs/studies/pc13.md, from benchmarks/results/pc12/
(and the product's earlier records).

    python benchmarks/pc12_report.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
PC12 = RESULTS / "pc12"
CONTACT = [(50, 67), (50, 57), (14, 66), (54, 76), (6, 23), (30, 36)]
#: The product before this round (global orientation, agreement filter 0): pcpair10's "product".
BEFORE = RESULTS / "point_clouds_train_global_dot0.jsonl"


def records(path: Path, **match) -> dict[tuple[int, int], float]:
    """``(source, target) -> mean error x 1000`` of the records of ``path`` with these fields (first wins)."""
    out: dict[tuple[int, int], float] = {}
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        r = json.loads(line)
        if "mean" in r and all(r.get(k) == v for k, v in match.items()):
            out.setdefault((r["source"], r["target"]), 1000 * r["mean"])
    return out


def mean(values) -> str:
    values = list(values)
    return f"{sum(values) / len(values):.1f}" if values else "–"


def table(columns: dict[str, dict[tuple[int, int], float]], base: dict[tuple[int, int], float]) -> str:
    """Markdown: one row per pair of ``base``, one column per run, and the means over contact and other pairs
    (each over the pairs the column has, with the product's mean on the same pairs in brackets)."""
    names = list(columns)
    lines = ["| pair | product | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    for p in base:
        cells = [f"{columns[n][p]:.1f}" if p in columns[n] else "–" for n in names]
        lines.append(f"| {p[0]} → {p[1]} | {base[p]:.1f} | " + " | ".join(cells) + " |")
    for label, group in (("contact pairs", [p for p in base if p in CONTACT]),
                         ("other pairs", [p for p in base if p not in CONTACT])):
        cells = []
        for n in names:
            have = [p for p in group if p in columns[n]]
            cells.append(f"**{mean(columns[n][p] for p in have)}** ({len(have)}; product "
                         f"{mean(base[p] for p in have)})" if have else "–")
        lines.append(f"| **mean, {label}** | **{mean(base[p] for p in group)}** ({len(group)}) | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    before = records(BEFORE, variant="vertices")
    eight = {p: before[p] for p in CONTACT + [(42, 52), (1, 5)]}
    sweep = {name: records(PC12 / f"contact8_{name}.jsonl") for name in
             ("kmax150", "kmax200", "lmw3", "lmw30", "lmw100", "eps0.03", "eps0.1", "smooth0", "smooth4")}
    sweep = {"topological_noise": records(PC12 / "contact6_topo.jsonl"), **sweep}
    print("## IFM parameters on the six contact pairs and two others\n")
    print(table(sweep, eight))
    rw = PC12 / "reweight.jsonl"
    print("\n## Edge weights after the construction (study)\n")
    print(table({v: records(rw, variant=v) for v in ("oracle", "soft0", "soft1", "soft2")}, eight))
    print("\n## 20 training pairs: the product with agreement weights\n")
    print(table({"weights (study)": records(rw, variant="soft1"),
                 "weights (product)": records(PC12 / "train20_weights.jsonl", variant="vertices"),
                 "topological_noise": records(PC12 / "train20_topo.jsonl", variant="vertices")}, before))
    mesh = records(RESULTS / "point_clouds_train.jsonl", variant="mesh")
    print("\n## Meshes, 20 training pairs: topological_noise\n")
    print(table({"topological_noise": records(PC12 / "train20_topo.jsonl", variant="mesh")}, mesh))
    res = records(RESULTS / "point_clouds_train12_resampled_dipole.jsonl", variant="resampled")
    print("\n## Resampled clouds, 12 training pairs\n")
    print(table({"weights": records(PC12 / "train12_resampled_weights.jsonl", variant="resampled")}, res))
    swap = PC12 / "stage_swap.jsonl"
    print("\n## Stage swap (initial map, final map)\n")
    runs = ("cloud", "mesh", "mesh_init_cloud_ifm", "cloud_init_mesh_ifm")
    print("| pair | " + " | ".join(runs) + " |\n" + "|---" * (len(runs) + 1) + "|")
    got = {}
    for line in swap.read_text().splitlines():
        r = json.loads(line)
        got.setdefault((r["source"], r["target"]), {})[r["run"]] = (1000 * r["initial"], 1000 * r["mean"])
    for p, row in got.items():
        print(f"| {p[0]} → {p[1]} | " + " | ".join(f"{row[n][0]:.0f} → {row[n][1]:.1f}" for n in runs) + " |")
    geo = PC12 / "landmark_geodesics.jsonl"
    print("\n## Landmark heat geodesics on the vertex clouds\n")
    print("| shape | relative error | shorter than 0.7 x | longer than 1.3 x |\n|---|---|---|---|")
    for line in geo.read_text().splitlines():
        r = json.loads(line)
        c = r["cloud"]
        print(f"| {r['shape']} | {c['rel_error']:.3f} | {100 * c['short']:.1f} % | {100 * c['long']:.1f} % |")


if __name__ == "__main__":
    main()
