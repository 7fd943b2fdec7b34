"""IFM*'s smooth steps across resolutions, on FAUST_r *training* shapes (run by hand).

Source ``tr_reg_000`` (5k) against ``tr_reg_005`` remeshed to 500 and 20k vertices (the same
pymeshlab remeshing as ``scale.py``), and the 20k copy of 000 against the 5k 005. Compares the
default (heat time in squared edge lengths of the finer mesh) with no smooth steps; error over the
.vts lines (each moved to the nearest remeshed vertex), x1e-3 of sqrt(source area). The heat time
measured on the target's or the source's mesh lost to the finer mesh's (docs/studies/ifm.md). Usage::

    python benchmarks/ifm_resolution_train.py [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from scale import ground_truth_lines, remeshed  # noqa: E402

from corrkit.datasets import LANDMARK_ROWS, read_vts, resolve_dataset  # noqa: E402

VARIANTS = {"default (heat time in edges of the finer mesh)": {}, "no smooth steps": {"smooth_steps": 0}}


def main(argv: list[str] | None = None) -> int:
    """Run every variant on the three resolution pairs and print the error table."""
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import HeatGeodesics
    from corrkit.pipeline import initial_map, refine
    from corrkit.shape import Shape
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser()
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    set_thread_budget(1)
    root = resolve_dataset(args.dataset)
    path = {i: root / f"tr_reg_{i:03d}.off" for i in (0, 5)}
    vts = {i: read_vts(root / "corres" / f"tr_reg_{i:03d}.vts") for i in (0, 5)}
    cases = [((0, None), (5, 500)), ((0, None), (5, 20000)), ((0, 20000), (5, None))]
    results = {}
    for (i, ni), (j, nj) in cases:
        src = path[i] if ni is None else remeshed(path[i], ni)
        tgt = path[j] if nj is None else remeshed(path[j], nj)
        gs = vts[i] if ni is None else ground_truth_lines(path[i], src, vts[i])
        gt = vts[j] if nj is None else ground_truth_lines(path[j], tgt, vts[j])
        M, N = Shape.load(src), Shape.load(tgt)
        gs_c, gt_c = M.file_to_clean[gs], N.file_to_clean[gt]
        lm = np.stack([gs_c[list(LANDMARK_ROWS)], gt_c[list(LANDMARK_ROWS)]], axis=1)
        init = initial_map(M, N, lm)
        lines = np.random.default_rng(0).choice(len(gs_c), 600, replace=False)  # a fixed subset of lines
        gs_c, gt_c = gs_c[lines], gt_c[lines]
        geo = HeatGeodesics(M.vertices, M.faces, W=M.laplacian[0], A=M.laplacian[1])
        name = f"{src.stem} ({M.n_vertices}) -> {tgt.stem} ({N.n_vertices})"
        results[name] = {}
        for label, params in VARIANTS.items():
            *_, last = refine(M, N, init, "ifm", {"samples": 500, **params})
            err = geodesic_errors(last.p2p, gs_c, gt_c, M, geo)
            results[name][label] = float(err.mean() * 1e3)
        print(name, {k: round(v, 1) for k, v in results[name].items()}, flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
