"""Markdown tables of the point-cloud, robust-Laplacian and partial-shape benchmarks (docs/studies/point_clouds.md).

Reads the JSON lines of :mod:`point_clouds` (test and training pairs) and :mod:`partial_shapes`
and prints the tables; errors are means over pairs of the per-pair mean geodesic error, x 1000
sqrt(area) of the source (the unit of docs/results.md), times are medians.

    python benchmarks/point_clouds_report.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
MESH_REFERENCE = 15.2  # docs/results.md: IFM (default), 45 test pairs, 5 landmarks
LABELS = {"mesh": "mesh, cotan Laplacian", "mesh_robust": "mesh, robust Laplacian",
          "vertices": "vertices as a point cloud, before (all 30 neighbours, tree normals)",
          "vertices_surface": "vertices as a point cloud (surface neighbourhoods, outside vote; default)",
          "resampled": "resampled cloud (5k, σ = 0.5 %)",
          "vertices_current": "vertices as a point cloud (default; vectorised one rings)",
          "resampled_current": "resampled cloud (5k, σ = 0.5 %; surface neighbourhoods, outside vote)",
          "vertices_normals_nodot": "vertices with the meshes' normals given, tilt filter only",
          "vertices_normals_dot0": "vertices with the meshes' normals given, + normal agreement (dot ≥ 0; default)",
          "vertices_normals_dot05": "vertices with the meshes' normals given, + normal agreement (dot ≥ 0.5)",
          "vertices_outside": "vertices, outside vote only (the signs before), partial=off",
          "vertices_global": "vertices, globally oriented normals (visibility + dipole), tilt filter only, partial=off",
          "vertices_global_dot0": "vertices, globally oriented normals + normal agreement (dot ≥ 0), partial=off"}
#: Runs after the vectorised one rings (docs/studies/point_clouds.md): file and the variant names they add.
CURRENT_RUNS = {"test": {"point_clouds_test_current.jsonl": {"vertices": "vertices_current",
                                                              "resampled": "resampled_current"},
                         "point_clouds_test_normals_dot0.jsonl": {"vertices_normals": "vertices_normals_dot0"}},
                "train": {"point_clouds_train_normals_nodot.jsonl": {"vertices_normals": "vertices_normals_nodot"},
                          "point_clouds_train_normals_dot0.jsonl": {"vertices_normals": "vertices_normals_dot0"},
                          "point_clouds_train_normals_dot0.5.jsonl": {"vertices_normals": "vertices_normals_dot05"},
                          "point_clouds_train_outside.jsonl": {"vertices": "vertices_outside"},
                          "point_clouds_train_global.jsonl": {"vertices": "vertices_global"},
                          "point_clouds_train_global_dot0.jsonl": {"vertices": "vertices_global_dot0"}}}
#: The globally oriented normals' test run (docs/studies/point_clouds.md, "Globally consistent orientation").
CURRENT_RUNS["test"]["point_clouds_test_global.jsonl"] = {"vertices": "vertices_global_default"}
LABELS["vertices_global_default"] = "vertices as a point cloud (globally oriented normals; default)"
#: The resampled clouds with the globally oriented normals and partial=auto (complete for clouds), run with
#: the meshes in one run so that the times compare (docs/studies/point_clouds.md, "Resampled clouds, 2026-12-21").
RESAMPLED_GLOBAL_RUN = "point_clouds_test_resampled_global.jsonl"
LABELS["resampled_global"] = ("resampled cloud (5k, σ = 0.5 %; globally oriented normals + agreement, "
                              "partial=auto; default, 2026-12-21)")
#: Runs of the current point-cloud default (docs/studies/point_clouds.md), kept apart from the earlier runs:
#: their "vertices" rows become "vertices_surface".
SURFACE_RUNS = {"test": "point_clouds_test_surface.jsonl", "train": "point_clouds_train_surface.jsonl"}


def _rows(name: str) -> list[dict]:
    """The records of ``name`` that have errors; failed pairs (``"error"``) are listed on stderr and left
    out, so every table compares the variants on the pairs all of them matched."""
    path = RESULTS / name
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    for r in rows:
        if "error" in r:
            sys.stderr.write(f"{name}: {r['variant']} {r['source']:03d}->{r['target']:03d} failed: {r['error']}\n")
    return [r for r in rows if "error" not in r]


def _by(rows: list[dict], key: str) -> dict[str, dict[tuple[int, int], dict]]:
    out: dict[str, dict[tuple[int, int], dict]] = {}
    for r in rows:
        out.setdefault(r[key], {})[(r["source"], r["target"])] = r
    return out


def clouds_table(rows: list[dict]) -> str:
    """Per variant on the pairs every variant has: error, ratio to meshes, eigenbasis and match times."""
    v = _by(rows, "variant")
    if "mesh" not in v:
        return "(no results)\n"
    common = set.intersection(*(set(d) for d in v.values()))
    mesh = np.mean([v["mesh"][p]["mean"] for p in common]) * 1000
    no87 = sorted(p for p in common if 87 not in p)
    mesh87 = np.mean([v["mesh"][p]["mean"] for p in no87]) * 1000
    lines = [f"{len(common)} pairs.\n", "| input | mean error | median of pair means | / mesh (this run) | "
             "/ 15.2 | pairs within 1.3x mesh | without shape 87 (/ mesh) | eigenbasis s per shape | "
             "Laplacian s per shape | match s per pair |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("mesh", "mesh_robust", "vertices", "vertices_surface", "resampled", "vertices_current",
                 "resampled_current", "vertices_normals_nodot", "vertices_normals_dot0", "vertices_normals_dot05",
                 "vertices_outside", "vertices_global", "vertices_global_dot0", "vertices_global_default",
                 "resampled_global"):
        if name not in v:
            continue
        d = [v[name][p] for p in sorted(common)]
        e = np.array([r["mean"] for r in d]) * 1000
        eig = np.median([t for r in d for t in r["eigenbasis_s"]])
        lap = np.median([t for r in d for t in r["laplacian_s"]])
        match = np.median([r["match_s"] for r in d])
        ref = np.array([v["mesh"][p]["mean"] for p in sorted(common)]) * 1000
        within = int((e <= 1.3 * ref).sum())
        e87 = np.mean([v[name][p]["mean"] for p in no87]) * 1000
        lines.append(f"| {LABELS[name]} | {e.mean():.1f} | {np.median(e):.1f} | {e.mean() / mesh:.2f} | "
                     f"{e.mean() / MESH_REFERENCE:.2f} | {within} of {len(common)} | {e87:.1f} ({e87 / mesh87:.2f}) | "
                     f"{eig:.2f} | {lap:.2f} | {match:.1f} |")
    return "\n".join(lines) + "\n"


def laplacian_table(sets: dict[str, list[dict]]) -> str:
    """Cotan against robust: mesh cotan, mesh robust, vertex cloud (robust point-cloud Laplacian)."""
    lines = ["| pairs | n | mesh cotan | mesh robust | robust better on | vertex cloud (robust) |",
             "|---|---|---|---|---|---|"]
    for label, rows in sets.items():
        v = _by(rows, "variant")
        if not {"mesh", "mesh_robust"} <= set(v):
            continue
        keys = set(v["mesh"]) & set(v["mesh_robust"]) & set(v.get("vertices", v["mesh"]))
        c = np.array([v["mesh"][p]["mean"] for p in sorted(keys)]) * 1000
        r = np.array([v["mesh_robust"][p]["mean"] for p in sorted(keys)]) * 1000
        pc = (f"{np.mean([v['vertices'][p]['mean'] for p in keys]) * 1000:.1f}" if "vertices" in v else "–")
        lines.append(f"| {label} | {len(keys)} | {c.mean():.1f} | {r.mean():.1f} | {int((r < c).sum())} of "
                     f"{len(keys)} | {pc} |")
    return "\n".join(lines) + "\n"


def partial_tables(rows: list[dict], full: list[dict]) -> str:
    """Partial targets (kept-part error against the full pair's) and partial sources (-1 precision/recall)."""
    runs = _by(rows, "run")
    mesh = _by(full, "variant").get("mesh", {})
    out = []
    kinds = [k for k in ("target:ifm:auto", "target:ifm:off", "target:zoomout:auto", "target:zoomout:off")
             if k in runs]
    if kinds:
        keys = set.intersection(*(set(runs[k]) for k in kinds)) & set(mesh)
        ref = np.array([mesh[p]["mean"] for p in sorted(keys)]) * 1000
        frac = np.array([runs[kinds[0]][p]["fraction"] for p in sorted(keys)])
        out += [f"Partial targets: {len(keys)} pairs, kept {frac.min():.2f}–{frac.max():.2f} of the area. "
                f"Full-shape IFM on the same pairs: {ref.mean():.1f}.\n",
                "| method | error on the kept part | / full-shape IFM | median / full, per pair | match s |",
                "|---|---|---|---|---|"]
        for k in kinds:
            e = np.array([runs[k][p]["mean"] for p in sorted(keys)]) * 1000
            s = np.median([runs[k][p]["match_s"] for p in keys])
            _, refiner, mode = k.split(":")
            name = {"ifm": "IFM", "zoomout": "ZoomOut"}[refiner] + (" partial-aware" if mode == "auto" else
                                                                   " ignoring partiality")
            out.append(f"| {name} | {e.mean():.1f} | {e.mean() / ref.mean():.2f} | {np.median(e / ref):.2f} | "
                       f"{s:.1f} |")
        out.append("")
    if "source:ifm:auto" in runs:
        d = list(runs["source:ifm:auto"].values())
        P = np.array([r["precision"] for r in d])
        R = np.array([r["recall"] for r in d])
        e = np.array([r["mean"] for r in d]) * 1000
        frac = np.array([r["fraction"] for r in d])
        out += [f"Partial sources (IFM, partial-aware): {len(d)} pairs, kept {frac.min():.2f}–{frac.max():.2f}.\n",
                "| precision of -1 | recall of -1 | worst precision | worst recall | error where both have a "
                "counterpart |", "|---|---|---|---|---|",
                f"| {P.mean():.3f} | {R.mean():.3f} | {P.min():.3f} | {R.min():.3f} | {e.mean():.1f} |", ""]
    return "\n".join(out) + "\n"


def _with_surface(rows: list[dict], which: str) -> list[dict]:
    """``rows`` and the surface-neighbourhood run's vertex-cloud rows as variant ``vertices_surface``."""
    extra = [{**r, "variant": "vertices_surface"} for r in _rows(SURFACE_RUNS[which]) if r["variant"] == "vertices"]
    return rows + extra


def _current(rows: list[dict], which: str, names: tuple[str, ...]) -> list[dict]:
    """The mesh rows of ``rows`` and the later runs' rows (:data:`CURRENT_RUNS`) named ``names``."""
    out = [r for r in rows if r["variant"] == "mesh"]
    for file, rename in CURRENT_RUNS[which].items():
        out += [{**r, "variant": rename[r["variant"]]} for r in _rows(file)
                if r["variant"] in rename and rename[r["variant"]] in names]
    return out


def main() -> None:
    test, train = _rows("point_clouds_test.jsonl"), _rows("point_clouds_train.jsonl")
    sys.stdout.write("## Point clouds (test pairs 80-89, 5 landmarks, IFM)\n\n"
                     + clouds_table(_with_surface(test, "test")) + "\n")
    sys.stdout.write("## Point clouds (training pairs, 5 landmarks, IFM)\n\n"
                     + clouds_table(_with_surface(train, "train")) + "\n")
    sys.stdout.write("## After the vectorised one rings (test pairs)\n\n"
                     + clouds_table(_current(test, "test", ("vertices_current", "resampled_current"))) + "\n"
                     + clouds_table(_current(test, "test", ("resampled_current",))) + "\n")
    sys.stdout.write("## Normals given with the cloud (test pairs)\n\n"
                     + clouds_table(_current(test, "test", ("vertices_normals_dot0",))
                                    + [{**r, "variant": "vertices_surface"} for r in _rows(SURFACE_RUNS["test"])
                                       if r["variant"] == "vertices"]) + "\n")
    sys.stdout.write("## Normals given with the cloud (training pairs)\n\n"
                     + clouds_table(_current(_with_surface(train, "train"), "train",
                                             ("vertices_normals_nodot", "vertices_normals_dot0"))
                                    + [{**r, "variant": "vertices_surface"} for r in _rows(SURFACE_RUNS["train"])
                                       if r["variant"] == "vertices"]) + "\n")
    sys.stdout.write("## Given normals, agreement threshold (training pairs)\n\n"
                     + clouds_table(_current(train, "train", ("vertices_normals_dot0", "vertices_normals_dot05")))
                     + "\n")
    surface = {w: [{**r, "variant": "vertices_surface"} for r in _rows(SURFACE_RUNS[w]) if r["variant"] == "vertices"]
               for w in ("test", "train")}
    sys.stdout.write("## Globally oriented normals (training pairs)\n\n"
                     + clouds_table(_current(train, "train", ("vertices_outside", "vertices_global",
                                                                     "vertices_global_dot0"))
                                    + surface["train"]) + "\n")
    sys.stdout.write("## Globally oriented normals (test pairs)\n\n"
                     + clouds_table(_current(test, "test", ("vertices_global_default", "vertices_normals_dot0"))
                                    + surface["test"]) + "\n")
    sys.stdout.write("## Resampled clouds with the current default, meshes in the same run (test pairs)\n\n"
                     + clouds_table([{**r, "variant": "resampled_global"} if r["variant"] == "resampled" else r
                                     for r in _rows(RESAMPLED_GLOBAL_RUN)]) + "\n")
    sys.stdout.write("## Cotan against robust\n\n" + laplacian_table({"training": train, "test": test}) + "\n")
    sys.stdout.write("## Partial shapes\n\n" + partial_tables(_rows("partial_test.jsonl"), test))


if __name__ == "__main__":
    main()
