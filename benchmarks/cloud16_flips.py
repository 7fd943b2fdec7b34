"""Round 16: vertex-cloud matches with two normal settings, and the product's own flip signals on each map.

For each pair (``--only i-j,...``), the vertex-cloud match of ``benchmarks/point_clouds.py``
(5 landmarks, ``fmap`` start, IFM, partial off) with the estimated normals of ``--normals``:

- ``gate``: :func:`corrkit.orientation.estimate_normals` with ``k`` None (the noise gate: PCA of 6
  on a clean cloud, 12 on a noisy one);
- ``pca12``: the PCA of 12 on every cloud (the product).

Each record has the mean geodesic error (x 1000 in the printout, as point_clouds.py) of the start
and of the result, and ground-truth-free signals of both maps: the correction loop's confidence
without its geodesic term (:func:`corrkit.map_scores.probe_confidence`, the automatic search's
re-ranking score) and the mean fold-over share (:func:`corrkit.confidence_signals.fold_signal`).
``benchmarks/cloud16_report.py`` picks between the two settings by those signals.

    python benchmarks/cloud16_flips.py --normals gate --only 53-64,3-37 \
        --out benchmarks/results/cloud16/flips_gate.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def use_normals(name: str) -> None:
    """Make every estimated normal of this process the setting ``name`` (``gate`` or ``pcaK``)."""
    from corrkit import orientation

    original, k = orientation.estimate_normals, None if name == "gate" else int(name[3:])
    orientation.estimate_normals = lambda P, _k=None: original(P, k)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--normals", default="gate")
    ap.add_argument("--only", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    use_normals(args.normals)
    from point_clouds import Shapes, correspondence_lines, landmarks_for

    from corrkit.confidence_signals import fold_signal
    from corrkit.map_scores import probe_confidence
    from corrkit.pipeline import eigenpairs_needed, run_match
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    shapes, ev = Shapes(eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))), ic.Evaluator()
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"]))
    for pair in args.only.split(","):
        i, j = (int(x) for x in pair.split("-"))
        if (i, j) in done:
            continue
        S, orig_M, _, _ = shapes.get("vertices", i)
        T, orig_N, _, _ = shapes.get("vertices", j)
        t = time.perf_counter()
        res = run_match(S, T, landmarks_for(i, j, orig_M, orig_N, S, T), "fmap", {"partial": "off"}, "ifm",
                        {"partial": "off"}, threads=1)
        match_s = time.perf_counter() - t
        truth = correspondence_lines(i, j)[orig_N]
        ok = truth >= 0
        D, scale = ev.distances(i), np.sqrt(ic.load_shape(i).area)
        rec = {"normals": args.normals, "source": i, "target": j, "match_s": match_s}
        for name, p2p in (("start", res.init.p2p), ("result", res.final.p2p)):
            p2p = np.asarray(p2p, dtype=np.int64)
            rec[f"{name}_mean"] = float((D[truth[ok], orig_M[p2p[ok]]] / scale).mean())
            t = time.perf_counter()
            rec[f"{name}_confidence"] = probe_confidence(S, T, p2p)
            rec[f"{name}_fold"] = float(fold_signal(S, T, p2p).mean())
            rec[f"{name}_signals_s"] = time.perf_counter() - t
        with out.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{args.normals} {i}->{j}: start {1000 * rec['start_mean']:.1f} (conf {rec['start_confidence']:.3f}, "
              f"fold {rec['start_fold']:.3f}), result {1000 * rec['result_mean']:.1f} "
              f"(conf {rec['result_confidence']:.3f}, fold {rec['result_fold']:.3f})", flush=True)


if __name__ == "__main__":
    main()
