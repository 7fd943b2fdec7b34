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
from scipy.spatial import cKDTree

from corrkit.geometry import tangent_frames
from corrkit.hypotheses import SampledPair


def twist_scores(pair: SampledPair, q: np.ndarray, pool: int = 16, keep: int = 6, cos: float = 0.5) -> dict:
    """The scores of the module docstring for the sampled map ``q``."""
    src, tgt = pair.source, pair.target
    pN, nN = tgt.vertices[pair.idx_N], tgt.normals[pair.idx_N]
    pM, nM = src.vertices[pair.idx_M], src.normals[pair.idx_M]
    nb = cKDTree(pN).query(pN, pool + 1)[1][:, 1:]
    ok = (np.einsum("ijd,id->ij", nN[nb], nN) > cos) & (np.einsum("ijd,id->ij", nM[q[nb]], nM[q]) > cos)
    ok &= np.cumsum(ok, axis=1) <= keep
    t1, t2 = tangent_frames(nN)
    s1, s2 = tangent_frames(nM[q])
    off, img = pN[nb] - pN[:, None], pM[q[nb]] - pM[q][:, None]
    o = np.stack([np.einsum("ird,id->ir", off, t1), np.einsum("ird,id->ir", off, t2)], 2) * ok[..., None]
    m = np.stack([np.einsum("ird,id->ir", img, s1), np.einsum("ird,id->ir", img, s2)], 2) * ok[..., None]
    A = np.einsum("ire,irf->ief", m, o) @ np.linalg.pinv(np.einsum("ire,irf->ief", o, o))
    W, _, Vt = np.linalg.svd(A)
    U = W @ Vt
    good = (ok.sum(1) >= 3) & (np.linalg.det(A) > 0)
    R2 = np.zeros((len(q), 3, 3))
    R2[:, :2, :2] = U
    R2[:, 2, 2] = 1.0
    FN = np.stack([t1, t2, nN], axis=2)  # columns: target frame
    FM = np.stack([s1, s2, nM[q]], axis=2)
    R = FM @ R2 @ np.transpose(FN, (0, 2, 1))
    a, j = np.nonzero(ok)
    b = nb[a, j]
    use = good[a] & good[b]
    a, b = a[use], b[use]
    rel = np.einsum("pji,pjk->pik", R[a], R[b])  # R_a^T R_b
    ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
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
