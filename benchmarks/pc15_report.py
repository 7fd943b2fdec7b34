"""Round 15's tables (docs/studies/pc15.md) from benchmarks/results/pc15/ and pc13's product run.

    python benchmarks/pc15_report.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "results"
CONTACT6 = [(50, 67), (50, 57), (14, 66), (54, 76), (6, 23), (30, 36)]
CONTACT = CONTACT6 + [(55, 66), (45, 57), (26, 60), (17, 57), (47, 56), (26, 53), (3, 37), (27, 41), (7, 58),
                      (16, 47)]
CONTROL = [(21, 24), (1, 5), (51, 64), (39, 48), (44, 74), (53, 64), (31, 68), (2, 61), (1, 68), (32, 33)]


def errors(*files: str) -> dict[tuple[int, int], float]:
    """``(source, target) -> mean error x 1000`` of the vertex-cloud records in ``files`` (first wins)."""
    return errors_of(*files)


def errors_of(*files: str, variant: str = "vertices") -> dict[tuple[int, int], float]:
    """As :func:`errors`, for the records of ``variant``."""
    out: dict[tuple[int, int], float] = {}
    for f in files:
        path = HERE / f
        if not path.exists():
            continue
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                if r.get("variant") == variant and "mean" in r:
                    out.setdefault((r["source"], r["target"]), 1000 * r["mean"])
    return out


def table(columns: dict[str, dict], pairs: list[tuple[int, int]], title: str) -> None:
    names = list(columns)
    print(f"\n**{title}**\n")
    print("| pair | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for p in pairs:
        cells = [f"{columns[n][p]:.1f}" if p in columns[n] else "–" for n in names]
        print(f"| {p[0]} → {p[1]} | " + " | ".join(cells) + " |")
    base = columns[names[0]]
    print()
    for n in names:
        common = [p for p in pairs if p in columns[n] and p in base]
        if common:
            m = np.mean([columns[n][p] for p in common])
            mb = np.mean([base[p] for p in common])
            worse = sum(columns[n][p] > base[p] + 2 for p in common)
            better = sum(columns[n][p] < base[p] - 2 for p in common)
            print(f"- {n}: mean {m:.1f} on {len(common)} pairs (product {mb:.1f}); better / worse by > 2: "
                  f"{better} / {worse}")


def main() -> None:
    other18 = errors("pc15/train_pca6_other18.jsonl")
    if other18:
        base = errors("pc13/train40_vertices_weights.jsonl")
        table({"product": base, "PCA of 6": other18}, sorted(other18), "pc13's other 18 training pairs")
    product = errors("pc15/train_product.jsonl", "pc13/train40_vertices_weights.jsonl")
    variants = {
        "product": product,
        "k_max 200": errors("pc15/train_kmax200.jsonl"),
        "mesh signs (oracle)": errors("pc15/signoracle_contact6.jsonl"),
        "mesh normals (oracle)": errors("pc15/meshnormals_contact6.jsonl"),  # all 26 pairs, despite the name
        "PCA of 6, mesh signs (oracle)": errors("pc15/signoracle6_contact6.jsonl"),
        "true shortcuts cut (oracle)": errors("pc15/cut_oracle_contact6.jsonl"),
    }
    extra = {n: errors(f) for n, f in (("landmark weight 3", "pc15/train_lw3.jsonl"),
                                       ("detour cut", "pc15/train_detour.jsonl"),
                                       ("PCA of 6", "pc15/train_pca6.jsonl"), ("PCA of 8", "pc15/train_pca8.jsonl"),
                                       ("PCA of 6, signs over 12", "pc15/train_pca6o12.jsonl"),
                                       ("PCA of 12, of 6 where over 20 degrees off", "pc15/train_mix20.jsonl"))}
    variants.update({n: e for n, e in extra.items() if e})
    table(variants, CONTACT, "contact pairs (pose 6 or 7)")
    table(variants, CONTACT6, "pc12's six contact pairs")
    table({n: v for n, v in variants.items() if any(p in v for p in CONTROL)}, CONTROL, "control pairs (relaxed)")
    resampled = {"product": errors_of("pc13/train12_resampled_weights.jsonl", variant="resampled"),
                 "PCA of 6": errors_of("pc15/train12_resampled_pca6.jsonl", variant="resampled"),
                 "PCA of 12, of 6 where over 20 degrees off": errors_of("pc15/train12_resampled_mix20.jsonl",
                                                                        variant="resampled")}
    table(resampled, list(resampled["product"]), "resampled clouds (train:12)")


if __name__ == "__main__":
    main()
