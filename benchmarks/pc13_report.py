"""The tables of docs/studies/pc13.md from benchmarks/results/pc13/ and pc12/ (and the product's earlier records).

Errors are the per-pair mean geodesic errors of benchmarks/point_clouds.py, x 1000 sqrt(area) of the
source; means are over pairs. Times are medians (eigenbasis and Laplacian: per shape; match: per pair).

    python benchmarks/pc13_report.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pc12_report import BEFORE, CONTACT, PC12, RESULTS, mean, records  # noqa: E402

PC13 = RESULTS / "pc13"
#: The test rows before this round (docs/point_clouds.md): vertex clouds, and meshes + resampled clouds.
TEST_BEFORE = {"vertices": RESULTS / "point_clouds_test_global.jsonl",
               "resampled": RESULTS / "point_clouds_test_resampled_guard.jsonl",
               "mesh": RESULTS / "point_clouds_test_resampled_guard.jsonl"}
TEST_NOW = {"vertices": PC13 / "point_clouds_test_vertices.jsonl",
            "resampled": PC13 / "point_clouds_test_mesh_resampled.jsonl",
            "mesh": PC13 / "point_clouds_test_mesh_resampled.jsonl"}


def fmt(x: float) -> str:
    return f"{x:.1f}" if np.isfinite(x) else "–"


def on_off_table(on: dict, off: dict, groups: dict[str, list]) -> str:
    """Markdown: per group of pairs, the mean without and with the weights, and wins / losses by over 1."""
    lines = ["| pairs | without weights | with weights | better / worse by > 1 |", "|---|---|---|---|"]
    for label, pairs in groups.items():
        have = [p for p in pairs if p in on and p in off]
        if not have:
            continue
        better = sum(on[p] < off[p] - 1 for p in have)
        worse = sum(on[p] > off[p] + 1 for p in have)
        lines.append(f"| {label} ({len(have)}) | {mean(off[p] for p in have)} | **{mean(on[p] for p in have)}** "
                     f"| {better} / {worse} |")
    return "\n".join(lines)


def per_pair(columns: dict[str, dict], pairs: list) -> str:
    names = list(columns)
    lines = ["| pair | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for p in pairs:
        lines.append(f"| {p[0]} → {p[1]} | " + " | ".join(fmt(columns[n].get(p, np.nan)) for n in names) + " |")
    return "\n".join(lines)


def study_table(title: str, columns: dict[str, dict], base: dict) -> str:
    """One pc12 study: the product and its variants on the pairs each has, with contact / other means."""
    lines = [f"**{title}**\n", "| pair | product | " + " | ".join(columns) + " |", "|---" * (len(columns) + 2) + "|"]
    for p in base:
        if any(p in c for c in columns.values()):
            lines.append(f"| {p[0]} → {p[1]} | {base[p]:.1f} | "
                         + " | ".join(fmt(c.get(p, np.nan)) for c in columns.values()) + " |")
    groups = (("contact", [p for p in base if p in CONTACT]), ("other", [p for p in base if p not in CONTACT]))
    for label, group in groups:
        have = [p for p in group if any(p in c for c in columns.values())]
        if have:
            cells = []
            for c in columns.values():
                mine = [p for p in have if p in c]
                cells.append("–" if not mine else f"{mean(c[p] for p in mine)}" + ("" if len(mine) == len(have) else
                                                              f" ({len(mine)}; product {mean(base[p] for p in mine)})"))
            lines.append(f"| mean, {label} ({len(have)}) | {mean(base[p] for p in have)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rows(path: Path, variant: str) -> list[dict]:
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r.get("variant") == variant and "mean" in r]


def test_table() -> str:
    """The 45 test pairs: each row before and now, its ratio to the same run's meshes, without shape 87, times."""
    mesh_now = {(r["source"], r["target"]): 1000 * r["mean"] for r in _rows(TEST_NOW["mesh"], "mesh")}
    lines = ["| input | before | now | now / mesh | without shape 87 (now / mesh) | pairs with 87 | "
             "within 1.3 x their mesh | eigenbasis s / shape | Laplacian s / shape | match s / pair |",
             "|---" * 10 + "|"]
    for variant in ("mesh", "vertices", "resampled"):
        now = {(r["source"], r["target"]): r for r in _rows(TEST_NOW[variant], variant)}
        before = records(TEST_BEFORE[variant], variant=variant)
        if not now:
            continue
        err = {p: 1000 * r["mean"] for p, r in now.items()}
        common = [p for p in err if p in mesh_now]
        no87 = [p for p in common if 87 not in p]
        with87 = [err[p] for p in common if 87 in p]
        shapes: dict[int, tuple[float, float]] = {}
        for r in now.values():
            for s, e, la in zip((r["source"], r["target"]), r["eigenbasis_s"], r["laplacian_s"], strict=True):
                shapes.setdefault(s, (e, la))
        eig = np.median([v[0] for v in shapes.values()])
        lap = np.median([v[1] for v in shapes.values()])
        match = np.median([r["match_s"] for r in now.values()])
        ratio = np.mean([err[p] for p in common]) / np.mean([mesh_now[p] for p in common])
        ratio87 = np.mean([err[p] for p in no87]) / np.mean([mesh_now[p] for p in no87])
        within = sum(err[p] <= 1.3 * mesh_now[p] for p in common)
        was = mean(before[p] for p in err if p in before)
        lines.append(f"| {variant} ({len(err)}) | {was} | **{mean(err.values())}** "
                     f"| {ratio:.2f} | {mean(err[p] for p in no87)} ({ratio87:.2f}) | "
                     f"{min(with87):.0f}–{max(with87):.0f} | {within} | {eig:.2f} | {lap:.2f} | {match:.1f} |")
    return "\n".join(lines)


def main() -> None:
    on = records(PC13 / "train40_vertices_weights.jsonl", variant="vertices")
    off = records(PC13 / "train40_vertices_noweights.jsonl", variant="vertices")
    pairs = list(on) or list(off)
    first, fresh = pairs[:20], pairs[20:]
    print("## Vertex clouds, 40 training pairs (train:40), with and without the weights, one code\n")
    print(on_off_table(on, off, {"all": pairs, "pc12's train:20": first, "fresh pairs 20-39": fresh,
                                 "pc12's six contact pairs": [p for p in first if p in CONTACT],
                                 "the other 34": [p for p in pairs if p not in CONTACT]}))
    pc12 = records(PC12 / "reweight.jsonl", variant="soft1")
    old = records(BEFORE, variant="vertices")
    print("\n" + per_pair({"without": off, "with": on, "pc12 (soft1)": pc12, "pc12's product before": old}, pairs))
    res_on = records(PC13 / "train12_resampled_weights.jsonl", variant="resampled")
    res_before = records(RESULTS / "point_clouds_train12_resampled_dipole.jsonl", variant="resampled")
    print("\n## Resampled clouds, 12 training pairs (train:12)\n")
    print(per_pair({"product before (round 11 file)": res_before, "with weights": res_on}, list(res_on)))
    print(f"| **mean** | {mean(res_before[p] for p in res_on)} | **{mean(res_on.values())}** |")
    guard = PC13 / "resampled_guard_train12.jsonl"
    if guard.is_file():
        g = [json.loads(line) for line in guard.read_text().splitlines() if line.strip()]
        print(f"\nShapes whose Laplacian the weights change: {sum(r['weighted'] for r in g)} of {len(g)}.")
    fac = PC13 / "weight_factors_vertices.jsonl"
    if fac.is_file():
        f = [json.loads(line) for line in fac.read_text().splitlines() if line.strip()]
        print(f"\n## Weight factors on {len(f)} training vertex clouds (0, 4, ..., 76)\n")
        print("| | min | mean | max |\n|---|---|---|---|")
        for key, label in (("factor_mean", "mean factor"), ("factor_p5", "5th percentile"),
                           ("below_half", "share under 0.5"), ("zero", "share exactly 0")):
            v = [r[key] for r in f]
            print(f"| {label} | {min(v):.3f} | {np.mean(v):.3f} | {max(v):.3f} |")
        print(f"\nShapes whose graph gains pieces: {sum(r['pieces1'] != r['pieces0'] for r in f)} of {len(f)}.")
    print("\n## Test pairs 80-89 (45 pairs, 5 landmarks, IFM)\n")
    print(test_table())
    before = records(BEFORE, variant="vertices")
    eight = {p: before[p] for p in CONTACT + [(42, 52), (1, 5)]}
    c8 = {n: records(PC12 / f"contact8_{n}.jsonl") for n in
          ("kmax150", "kmax200", "lmw3", "lmw30", "lmw100", "eps0.03", "eps0.1", "smooth0", "smooth4")}
    print("\n## pc12's IFM-parameter studies (vertex clouds, no weights; product: k_max 100, landmark weight 10, "
          "Sinkhorn eps 0.01, smooth_steps 2)\n")
    print(study_table("topological_noise", {"on (6 pairs)": records(PC12 / "contact6_topo.jsonl"),
                                            "on (train:20)": records(PC12 / "train20_topo.jsonl", variant="vertices")},
                      before))
    print(study_table("k_max", {"150": c8["kmax150"], "200": c8["kmax200"]}, eight))
    print(study_table("landmark weight", {"3": c8["lmw3"], "30": c8["lmw30"], "100": c8["lmw100"]}, eight))
    print(study_table("Sinkhorn eps", {"0.03": c8["eps0.03"], "0.1": c8["eps0.1"]}, eight))
    print(study_table("smooth steps", {"0": c8["smooth0"], "4": c8["smooth4"]}, eight))
    print(stage_swap_table())
    print(landmark_geodesics_table())
    print("\n## Landmark heat geodesics on vertex clouds, without and with the weights\n")
    print(weighted_geodesics_table())
    print("\n## The weights for the eigenbasis only or the geodesics only (training)\n")
    print(geodesic_split_table())


def stage_swap_table() -> str:
    """pc12's stage swap: initial map -> final map error of each run (benchmarks/pc12_stage_swap.py)."""
    runs = ("cloud", "mesh", "mesh_init_cloud_ifm", "cloud_init_mesh_ifm")
    got: dict = {}
    for line in (PC12 / "stage_swap.jsonl").read_text().splitlines():
        r = json.loads(line)
        got.setdefault((r["source"], r["target"]), {})[r["run"]] = (1000 * r["initial"], 1000 * r["mean"])
    lines = ["**Stage swap** (initial map → IFM result)\n", "| pair | " + " | ".join(runs) + " |",
             "|---" * (len(runs) + 1) + "|"]
    for p, row in got.items():
        lines.append(f"| {p[0]} → {p[1]} | " + " | ".join(f"{row[n][0]:.0f} → {row[n][1]:.1f}" for n in runs) + " |")
    return "\n".join(lines) + "\n"


def weighted_geodesics_table() -> str:
    """Landmark heat geodesics on vertex clouds without (pc12) and with the weights (pc13), same shapes."""
    def load(path: Path) -> dict[int, dict]:
        if not path.is_file():
            return {}
        return {r["shape"]: r["cloud"] for r in map(json.loads, path.read_text().splitlines())}

    before, after = load(PC12 / "landmark_geodesics.jsonl"), load(PC13 / "landmark_geodesics_weights.jsonl")
    lines = ["| shape | relative error, without → with | shorter than 0.7 × | longer than 1.3 × |",
             "|---|---|---|---|"]
    for shape, a in after.items():
        b = before[shape]
        lines.append(f"| {shape} | {b['rel_error']:.3f} → **{a['rel_error']:.3f}** | {100 * b['short']:.1f} → "
                     f"{100 * a['short']:.1f} % | {100 * b['long']:.1f} → {100 * a['long']:.1f} % |")
    return "\n".join(lines)


def geodesic_split_table() -> str:
    """The weights for the eigenbasis only / the geodesics only against both and neither (training)."""
    cols = {"neither": records(PC13 / "train40_vertices_noweights.jsonl", variant="vertices"),
            "both (product)": records(PC13 / "train40_vertices_weights.jsonl", variant="vertices"),
            "eigenbasis only": records(PC13 / "train_vertices_unweighted_geodesics.jsonl", variant="vertices"),
            "geodesics only": records(PC13 / "train_vertices_weighted_geodesics_only.jsonl", variant="vertices")}
    pairs = [p for p in cols["eigenbasis only"] if p in cols["geodesics only"]]
    lines = [per_pair(cols, pairs)]
    for label, group in (("pc12's six contact pairs", [p for p in pairs if p in CONTACT]),
                         ("the fresh pairs", [p for p in pairs if p not in CONTACT])):
        if group:
            lines.append(f"| **mean, {label} ({len(group)})** | "
                         + " | ".join(f"**{mean(c[p] for p in group)}**" for c in cols.values()) + " |")
    return "\n".join(lines)


def landmark_geodesics_table() -> str:
    """pc12's landmark heat geodesics on vertex clouds against the mesh's (benchmarks/pc12_landmark_geodesics.py)."""
    lines = ["**Landmark heat geodesics on the vertex clouds** (no weights)\n",
             "| shape | relative error | shorter than 0.7 × | longer than 1.3 × |", "|---|---|---|---|"]
    for line in (PC12 / "landmark_geodesics.jsonl").read_text().splitlines():
        r = json.loads(line)
        c = r["cloud"]
        lines.append(f"| {r['shape']} | {c['rel_error']:.3f} | {100 * c['short']:.1f} % | {100 * c['long']:.1f} % |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
