"""IFM on a partial target whose functional-map fits down-weight the vertices near the cut (round 14, study).

``plane14_diagnose.py`` found the product's error highest next to the cut, where the part's spectral
functions see a boundary the full shape lacks; those vertices' matches also enter every fit of
``C``. Here IFM runs again from the product's saved start (``--maps``) with the area ratio it used:

- ``product``: the product's IFM with the keep-start rule, without the boundary re-match (it must
  give the saved result);
- ``fit<b>``: every fit of ``C`` (Algorithm 1's steps and the smooth steps) a weighted least-squares
  fit, each part vertex weighted by ``clip(d / b, 0.05, 1)`` with ``d`` its distance to the cut in
  sqrt(area) of the full body (:func:`corrkit.partial_band.boundary_distance`);
- ``fit<b>+band``: the same, then the product's boundary re-match.

The weights enter by patching ``PartialBases.fmap`` and ``corrkit.maps.p2p_to_fmap`` in this process.

    python benchmarks/plane14_fit.py --maps /tmp/plane14 --cuts 18 --variants product,fit0.1,fit0.2 \
        --out benchmarks/results/plane14/fit_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402

#: The per-vertex weights of the part (the target) while a weighted variant runs; None: the product.
WEIGHTS: dict = {"w": None}


def weighted_lstsq(A: np.ndarray, Y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``argmin_C sum_i w_i ||A_i C - Y_i||^2``."""
    r = np.sqrt(w)[:, None]
    return np.linalg.lstsq(A * r, Y * r, rcond=None)[0]


def install() -> None:
    """Patch the fits of :class:`corrkit.partial_refine.PartialBases` and of the smooth steps."""
    import corrkit.maps as maps
    from corrkit.partial_refine import PartialBases

    plain_fmap, plain_p2p_to_fmap = PartialBases.fmap, maps.p2p_to_fmap

    def fmap(self, p2p, kM, kN):
        w = WEIGHTS["w"]
        if w is None or self.tracker.partiality.side != "target":
            return plain_fmap(self, p2p, kM, kN)
        p = self.pair
        rows = w if p.idx_N is None else w[p.idx_N]
        if p.mass_N is not None:
            rows = rows * p.mass_N
        return weighted_lstsq(p.phi_N[:, :kN], p.phi_M[p2p, :kM], rows)

    def p2p_to_fmap(p2p, evecs_M, evecs_N, mass_N):
        w = WEIGHTS["w"]
        if w is None or mass_N is None or len(mass_N) != len(w) or len(p2p) != len(w):
            return plain_p2p_to_fmap(p2p, evecs_M, evecs_N, mass_N)
        return weighted_lstsq(evecs_N, evecs_M[p2p], w * mass_N)

    PartialBases.fmap = fmap
    maps.p2p_to_fmap = p2p_to_fmap


def run(M, T, lm, start: np.ndarray, ratio: float, weights: np.ndarray | None) -> np.ndarray:
    from corrkit.ifm import ifm_refiner
    from corrkit.partial import Partiality
    from corrkit.partial_refine import init_from_map

    WEIGHTS["w"] = weights
    try:
        init = init_from_map(M, T, start, Partiality("target", ratio), 30, lm)
        states = ifm_refiner(M, T, init, partial="target", partial_ratio=ratio, partial_boundary=False)
        return np.asarray(deque(states, maxlen=1)[0].p2p, dtype=np.int64)
    finally:
        WEIGHTS["w"] = None


def main(argv=None) -> None:
    from corrkit.partial_band import boundary_rematch
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", default="/tmp/plane14")
    ap.add_argument("--cuts", type=int, default=18, help="the first N training pairs that have saved maps")
    ap.add_argument("--variants", default="product,fit0.1,fit0.2")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    set_thread_budget(1)
    install()
    evaluator = ic.Evaluator()
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"], r["variant"]))
    cuts = [(i, j) for i, j in ic.train_pairs(200) if (Path(args.maps) / f"maps_{i:03d}_{j:03d}.npz").is_file()]
    for i, j in cuts[:args.cuts]:
        z = np.load(Path(args.maps) / f"maps_{i:03d}_{j:03d}.npz")
        M, T, kept, inv, lm, gt, fraction = cut_target_pair(i, j)
        error = kept_error(evaluator, i, M, gt)
        ratio = float(z["ratio"])
        unit = np.sqrt(T.area / min(max(ratio, 0.25), 1.0))
        for name in args.variants.split(","):
            if (i, j, name) in done:
                continue
            t = time.perf_counter()
            base = name.removesuffix("+band")
            weights = None if base == "product" else np.clip(z["dist"] / (float(base[3:]) * unit), 0.05, 1.0)
            land = run(M, T, lm, z["start"], ratio, weights)
            if name.endswith("+band"):
                land = boundary_rematch(T, M, land, ratio, lm[:, 1], lm[:, 0])[0]
            rec = {"source": i, "target": j, "variant": name, "landmarks": int(len(lm)), "fraction": fraction,
                   "mean": error(land), "saved": error(z["final"]), "seconds": time.perf_counter() - t}
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{i:03d}->{j:03d} lm {len(lm)} {name:12s} {1000 * rec['mean']:6.1f} "
                  f"(saved {1000 * rec['saved']:.1f}) {rec['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
