"""Why a first map does not reveal a vertex cloud's shortcuts (the partner-repair study, one pair).

For one FAUST_r pair of vertex clouds (``--pair i-j``), after the product's match (IFM, 5 landmarks,
partial off), every edge of each cloud's Laplacian is labelled a true shortcut when its mesh
geodesic exceeds 3 x its length. Printed for the true shortcuts and the other edges: quantiles of
the edge length (in mean spacings ``h``), of its tilt against the normals, of the normals' dot
product and of the *stretch* (the images' distance on the partner in partner spacings, per own
spacing); then how many edges each stretch threshold cuts and how many of them are true shortcuts;
then the same with the images' preimage sets (every partner point mapped onto the edge's ends by
the map the other way, from ``C``).

    python benchmarks/point_cloud_pair_repair_diagnose.py --pair 14-66
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from point_cloud_pair_repair import match  # noqa: E402
from point_clouds import Shapes, landmarks_for  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pair", default="14-66")
    args = ap.parse_args(argv)
    from cloud_repair_study import source_images

    from corrkit.pipeline import eigenpairs_needed
    from corrkit.pointcloud import mean_spacing
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    ev, shapes = ic.Evaluator(), Shapes(k)
    i, j = (int(x) for x in args.pair.split("-"))
    S, oM, _, _ = shapes.get("vertices", i)
    T, oN, _, _ = shapes.get("vertices", j)
    res, _, _ = match(S, T, landmarks_for(i, j, oM, oN, S, T), k)
    to_T = source_images(S, T, res.final.C)
    for name, X, Y, fwd, bwd, sid in (("target", T, S, res.p2p, to_T, j), ("source", S, T, to_T, res.p2p, i)):
        W = sp.triu(X.laplacian[0], 1).tocoo()
        a, b = W.row, W.col
        P, N = X.vertices, X.normals
        d = np.linalg.norm(P[a] - P[b], axis=1)
        h = mean_spacing(P)
        true = ev.distances(sid)[a, b] > 3 * d
        e = (P[b] - P[a]) / d[:, None]
        tilt = np.maximum(np.abs((e * N[a]).sum(1)), np.abs((e * N[b]).sum(1)))
        dot = (N[a] * N[b]).sum(1)
        Q, hp = Y.vertices[fwd], mean_spacing(Y.vertices)
        stretch = np.linalg.norm(Q[a] - Q[b], axis=1) / hp / np.maximum(d / h, 1)
        print(f"{name} {sid}: {len(a)} Laplacian edges, {int(true.sum())} true shortcuts "
              f"({W.data[true].sum() / W.data.sum():.3f} of the weight)")
        for q in (0.1, 0.5, 0.9):
            print(f"  quantile {q}: (true / other) length/h {np.quantile(d[true] / h, q):.2f} / "
                  f"{np.quantile(d[~true] / h, q):.2f}, tilt {np.quantile(tilt[true], q):.2f} / "
                  f"{np.quantile(tilt[~true], q):.2f}, normal dot {np.quantile(dot[true], q):.2f} / "
                  f"{np.quantile(dot[~true], q):.2f}, stretch {np.quantile(stretch[true], q):.1f} / "
                  f"{np.quantile(stretch[~true], q):.1f}")
        for c in (2, 4, 8, 16):
            cut = stretch > c
            print(f"  stretch > {c}: {int(cut.sum())} cut, {int((cut & true).sum())} true")
        sets = [[int(fwd[v])] for v in range(len(P))]
        for y, v in enumerate(bwd):
            sets[v].append(y)
        widest = np.array([np.linalg.norm(Y.vertices[sets[u]][:, None] - Y.vertices[sets[w]][None], axis=2).max()
                           for u, w in zip(a, b, strict=True)]) / hp
        for c in (4, 8, 16):
            cut = widest > c
            print(f"  preimage sets > {c} partner spacings apart: {int(cut.sum())} cut, {int((cut & true).sum())} true")


if __name__ == "__main__":
    main()
