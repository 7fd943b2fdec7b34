"""The evaluation floor of the resampled point-cloud row: the error of a perfect map.

A matched source sample counts as its nearest original vertex, so even a perfect map errs by the
geodesic distance from a target point's true source vertex to the nearest vertex that some source
sample stands for. This prints that distance, averaged over the target points, per pair (units of
1e-3 sqrt(area) of the source; samples as in ``benchmarks/point_clouds.py``: 5000, noise 0.5 %,
seed 1000 + shape).

    python benchmarks/point_cloud_resampled_floor.py --pairs train:12
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds as pcb  # noqa: E402


def floor(i: int, j: int, evaluator: ic.Evaluator) -> float:
    """Mean error of a perfect map from the resampled cloud of ``i`` to that of ``j``."""
    from corrkit.derive import resample_surface

    mi, mj = ic.load_shape(i), ic.load_shape(j)
    _, orig_M = resample_surface(mi.vertices, mi.faces, 5000, 0.005, seed=1000 + i)
    _, orig_N = resample_surface(mj.vertices, mj.faces, 5000, 0.005, seed=1000 + j)
    truth = pcb.correspondence_lines(i, j)[orig_N]
    D = evaluator.distances(i)
    return float(D[truth[truth >= 0]][:, np.unique(orig_M)].min(axis=1).mean() / np.sqrt(mi.area))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", default="train:12", help="'test' or 'train:N' as in point_clouds.py")
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    pairs = ic.test_pairs_80_89() if args.pairs == "test" else ic.train_pairs(int(args.pairs.split(":")[1]))
    evaluator, out = ic.Evaluator(), []
    for i, j in pairs:
        out.append(floor(i, j, evaluator))
        print(f"{i:03d}->{j:03d} floor {1000 * out[-1]:.2f}", flush=True)
    print(f"mean floor {1000 * np.mean(out):.2f}")


if __name__ == "__main__":
    main()
