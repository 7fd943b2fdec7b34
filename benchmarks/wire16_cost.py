"""Round 16 (wire16): what the product's ``cloud_normals`` choice costs on vertex-cloud pairs, in one process.

For each pair (``--only i-j,...``, FAUST_r training shapes), ``corrkit.pipeline.run_match`` on fresh
vertex clouds (``benchmarks/point_clouds.py``'s construction, 5 landmarks, ``fmap`` + IFM, partial
off, one thread, no disk cache) with ``cloud_normals`` ``pca12`` (one match, the normals before
round 16) and ``choose`` (the default: the gate's match, the PCA of 12's, the map of higher
confidence), alternately in the same process. The time covers the Laplacians and eigenbases of the
clouds (the gate's shapes are new ones) as well as the matches.

    python benchmarks/wire16_cost.py --only 50-67,3-37 --out benchmarks/results/wire16/cost.jsonl
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    os.environ["CORRKIT_NO_CACHE"] = "1"
    import ifm_common as ic
    from point_clouds import landmarks_for

    from corrkit.derive import vertex_cloud
    from corrkit.pipeline import run_match
    from corrkit.shape import Shape
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    for pair in args.only.split(","):
        i, j = (int(x) for x in pair.split("-"))
        M, N = ic.load_shape(i), ic.load_shape(j)
        rec = {"source": i, "target": j}
        for setting in ("pca12", "choose"):
            S, T = Shape(vertex_cloud(M.vertices), None, "S"), Shape(vertex_cloud(N.vertices), None, "T")
            orig = np.arange(M.n_vertices), np.arange(N.n_vertices)
            lm = landmarks_for(i, j, orig[0], orig[1], S, T)
            t = time.perf_counter()
            res = run_match(S, T, lm, "fmap", {"partial": "off"}, "ifm", {"partial": "off"}, threads=1,
                            cloud_normals=setting)
            rec[f"{setting}_s"] = time.perf_counter() - t
            rec[f"{setting}_normals"] = res.cloud_normals
        rec["ratio"] = rec["choose_s"] / rec["pca12_s"]
        with Path(args.out).open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{i}->{j}: pca12 {rec['pca12_s']:.1f} s, choose {rec['choose_s']:.1f} s ({rec['ratio']:.2f}x)",
              flush=True)


if __name__ == "__main__":
    main()
