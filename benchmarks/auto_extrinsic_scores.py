"""Issue 16 study: extrinsic rigid consistency of the coarse maps (Smooth Shells' idea, training only).

Smooth Shells (Eisenberger et al., CVPR 2020) tells sign hypotheses apart by how well the shapes'
*extrinsic* geometry aligns under the map, the coordinates smoothed in the low eigenbasis. Here
without its deformation model: for a sampled map ``q`` the best proper rigid motion (Kabsch, no
reflection) from the target samples' positions to their images on the source, and the residual
RMS over ``sqrt(area)`` (both shapes have similar areas). It does not depend on how the shapes lie
in space. A right map between two poses leaves the pose difference as residual; a 180-degree turn
whose head and feet are not turned leaves that as well, and a mirror image cannot be fitted by a
rotation at all. Variants: the raw positions (``pr_raw``), positions smoothed on the first 10 and
30 eigenfunctions (``pr_s10``, ``pr_s30``), and the torso-free variant ``pr_s10_top`` (residual
over the worst quarter of the samples).

    python benchmarks/auto_extrinsic_scores.py OUT.jsonl [--limit N]
    python benchmarks/auto_local_report.py OUT.jsonl      # rule tables
"""

from __future__ import annotations

import argparse

import numpy as np
from auto_local_scores import run_study


def kabsch_residuals(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Per-row distances ``(n,)`` after the best proper rigid motion taking ``X (n, 3)`` to ``Y (n, 3)``."""
    xc, yc = X - X.mean(0), Y - Y.mean(0)
    U, _, Vt = np.linalg.svd(xc.T @ yc)
    d = np.sign(np.linalg.det(U @ Vt))
    R = U @ np.diag([1.0, 1.0, d]) @ Vt  # x R ~ y
    return np.linalg.norm(xc @ R - yc, axis=1)


def smoothed_positions(shape, idx: np.ndarray, k: int) -> np.ndarray:
    """The vertex positions projected on the first ``k`` eigenfunctions, at the vertices ``idx``."""
    _, phi = shape.eigenbasis(max(k, 50))
    phi = phi[:, :k]
    return phi[idx] @ (phi.T @ (shape.mass[:, None] * shape.vertices))


def make_scorer(M, N, pair):
    """The q -> scores function of one pair (module docstring)."""
    scale = 1.0 / np.sqrt(0.5 * (M.area + N.area))
    pos = {"raw": (M.vertices[pair.idx_M], N.vertices[pair.idx_N])}
    for k in (10, 30):
        pos[f"s{k}"] = (smoothed_positions(M, pair.idx_M, k), smoothed_positions(N, pair.idx_N, k))

    def score(q: np.ndarray) -> dict:
        out = {}
        for name, (pM, pN) in pos.items():
            r = kabsch_residuals(pN, pM[q]) * scale
            out[f"pr_{name}"] = float(np.sqrt((r**2).mean()))
            if name == "s10":
                out["pr_s10_top"] = float(np.sort(r)[-len(r) // 4:].mean())
        return out

    return score


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    run_study(args.out, args.limit, make_scorer, ("pr_raw", "pr_s10", "pr_s30"))


if __name__ == "__main__":
    main()
