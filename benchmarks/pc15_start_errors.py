"""Round 15: the error of the initial map and of IFM's result on vertex-cloud pairs, per normal variant.

For each pair of ``--pairs`` (``i-j``), the product's vertex-cloud match (5 landmarks, ``fmap``
start, IFM, partial off) with the estimated normals of ``--variant`` (``product`` or any variant of
``pc15_normal_variants.py``); prints the mean geodesic error (x 1000, as point_clouds.py) of the
start and of the result. It tells whether a variant's loss begins in the start or in IFM.

    python benchmarks/pc15_start_errors.py --pairs 53-64,3-37 --variant pca6
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", default="53-64,3-37")
    ap.add_argument("--variant", default="product")
    args = ap.parse_args(argv)
    if args.variant != "product":
        import pc15_normal_variants

        pc15_normal_variants.use_variant(args.variant)
    from point_clouds import Shapes, correspondence_lines, landmarks_for

    from corrkit.pipeline import eigenpairs_needed, run_match
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    shapes, ev = Shapes(eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))), ic.Evaluator()
    for pair in args.pairs.split(","):
        i, j = (int(x) for x in pair.split("-"))
        S, orig_M, _, _ = shapes.get("vertices", i)
        T, orig_N, _, _ = shapes.get("vertices", j)
        res = run_match(S, T, landmarks_for(i, j, orig_M, orig_N, S, T), "fmap", {"partial": "off"}, "ifm",
                        {"partial": "off"}, threads=1)
        truth = correspondence_lines(i, j)[orig_N]
        ok = truth >= 0
        D, scale = ev.distances(i), np.sqrt(ic.load_shape(i).area)
        start, result = (float(1000 * (D[truth[ok], orig_M[np.asarray(p2p)[ok]]] / scale).mean())
                         for p2p in (res.init.p2p, res.final.p2p))
        print(f"{args.variant} {i}->{j}: start {start:.1f}, result {result:.1f}", flush=True)


if __name__ == "__main__":
    main()
