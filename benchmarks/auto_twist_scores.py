"""Issue 16 study: the twist of a coarse map between neighbouring samples (training pairs only).

The search's turns keep the surface orientation everywhere, the feet included
(auto_turn_orientation.py), so they must twist somewhere: the legs are turned by 180 degrees about
the vertical axis and the feet are not, so the map's local rotation changes by about 180 degrees
across the ankles. For a right map between two poses, neighbouring samples' local rotations differ
by the bending at the joints only.

Per target sample ``a`` (filtered neighbourhoods of auto_turn_orientation.filtered_reversal): the
least-squares 2x2 map between the tangent planes, its rotation part ``U`` (polar decomposition),
and the 3D rotation ``R_a = F_M diag(U, 1) F_N^T`` from the target's tangent frame at ``a`` to the
source's at ``q[a]``. For each kept neighbour pair ``(a, b)`` (both orientation-preserving): the angle
of ``R_a^T R_b``. Scores: ``tw_p95``, ``tw_p99`` (percentiles of the angles, degrees) and ``tw_f90``,
``tw_f135`` (fraction of pairs above 90 / 135 degrees). Errors ``e`` from
results/auto_flip_scores.jsonl, as in auto_local_scores.py.

    python benchmarks/auto_twist_scores.py OUT.jsonl [--limit N]
"""

from __future__ import annotations

import argparse

import numpy as np
from auto_local_scores import run_study

from corrkit.map_scores import rotation_angles
from corrkit.sampled_pair import SampledPair


def twist_scores(pair: SampledPair, q: np.ndarray) -> dict:
    """The scores of the module docstring for the sampled map ``q`` (corrkit.map_scores.rotation_angles)."""
    ang = rotation_angles(pair, q)
    if not len(ang):
        return {"tw_p95": 0.0, "tw_p99": 0.0, "tw_f90": 0.0, "tw_f135": 0.0}
    return {"tw_p95": float(np.percentile(ang, 95)), "tw_p99": float(np.percentile(ang, 99)),
            "tw_f90": float((ang > 90).mean()), "tw_f135": float((ang > 135).mean())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    run_study(args.out, args.limit, lambda M, N, pair: lambda q: twist_scores(pair, q), ("tw_p99", "tw_f90"))


if __name__ == "__main__":
    main()
