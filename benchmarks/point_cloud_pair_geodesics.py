"""Vertex clouds: IFM's landmark geodesics repaired from the partner shape, then matched again.

A shortcut makes a cloud's heat geodesics too short, never too long. After a first map (the
product's vertex-cloud match, as benchmarks/point_clouds.py), each shape's geodesic distances from
the landmarks are raised to those of the partner pulled back through the map (``max``: where the
partner keeps two parts apart that this shape joins, the partner's distance is the larger one),
and the pair is matched again with those rows in IFM's landmark term (seeded into
:func:`corrkit.constraints.landmark_distances`' per-shape cache). Variants:

- ``max``: ``max(own, partner pulled back)`` on both shapes;
- ``oracle``: the meshes' own geodesics from the landmarks (the ceiling of any repair of the term).

    python benchmarks/point_cloud_pair_geodesics.py --only 14-66 \
        --out benchmarks/results/point_cloud_pair_geodesics_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import OrderedDict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from point_cloud_pair_repair import error_of, match  # noqa: E402
from point_clouds import Shapes, landmarks_for  # noqa: E402


def fresh(shape):
    """A new Shape object with ``shape``'s Laplacian, normals and eigenbasis (a new geodesic cache entry)."""
    from corrkit.shape import Shape

    out = Shape(shape.vertices, None, shape.name)
    for attr in ("laplacian", "normals"):
        out.__dict__[attr] = getattr(shape, attr)
    out._eig = shape._eig
    return out


def seed_rows(shape, vertices: np.ndarray, rows: np.ndarray) -> None:
    """Make :func:`corrkit.constraints.landmark_distances` return ``rows`` for ``vertices`` of ``shape``."""
    from corrkit import constraints
    from corrkit.geodesics import geodesic_solver

    constraints._geodesic_cache[shape] = {"solver": geodesic_solver(shape),
                                          "rows": OrderedDict((int(v), r) for v, r in zip(vertices, rows, strict=True))}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", required=True, help="comma-separated i-j pairs")
    ap.add_argument("--variants", default="max,oracle")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from cloud_repair_study import source_images

    from corrkit.constraints import landmark_distances
    from corrkit.pipeline import eigenpairs_needed
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["variant"], r["source"], r["target"]))
    shapes, evaluator = Shapes(k), ic.Evaluator()
    for p in args.only.split(","):
        i, j = (int(x) for x in p.split("-"))
        todo = [v for v in args.variants.split(",") if (v, i, j) not in done]
        if not todo:
            continue
        S, orig_M, _, _ = shapes.get("vertices", i)
        T, orig_N, _, _ = shapes.get("vertices", j)
        lm = landmarks_for(i, j, orig_M, orig_N, S, T)
        first, _, _ = match(S, T, lm, k)
        recs = [{"variant": "product", "source": i, "target": j,
                 "mean": error_of(first, i, j, orig_M, orig_N, evaluator)}]
        dS, dT = landmark_distances(S, lm[:, 0]), landmark_distances(T, lm[:, 1])
        scale = np.sqrt(T.area / S.area)
        for v in todo:
            S2, T2 = fresh(S), fresh(T)
            if v == "max":
                to_T = source_images(S, T, first.final.C)
                rows_S = np.maximum(dS, dT[:, to_T] / scale)
                rows_T = np.maximum(dT, dS[:, first.p2p] * scale)
            elif v == "oracle":
                rows_S = evaluator.distances(i)[lm[:, 0]].astype(np.float64)
                rows_T = evaluator.distances(j)[lm[:, 1]].astype(np.float64)
            else:
                raise ValueError(v)
            seed_rows(S2, lm[:, 0], rows_S)
            seed_rows(T2, lm[:, 1], rows_T)
            res, _, t = match(S2, T2, lm, k)
            recs.append({"variant": v, "source": i, "target": j, "mean": error_of(res, i, j, orig_M, orig_N, evaluator),
                         "row_change": [float(np.abs(rows_S - dS).mean()), float(np.abs(rows_T - dT).mean())],
                         "match_s": t})
        with out.open("a") as fh:
            for rec in recs:
                if (rec["variant"], i, j) not in done:
                    fh.write(json.dumps(rec) + "\n")
        print(" ".join(f"{r['variant']} {1000 * r['mean']:.1f}" for r in recs), f"({i}->{j})", flush=True)


if __name__ == "__main__":
    main()
