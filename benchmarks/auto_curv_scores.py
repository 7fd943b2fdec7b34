"""Issue 16 study: an extrinsic score against the turns, smoothed mean curvature (training pairs only).

A 180-degree turn of the body about the vertical axis sends the front of the torso to the back and
keeps the surface orientation (auto_local_scores.py: even the feet keep it). Intrinsic descriptors
(WKS, HKS) barely tell the front of a body from its back; its *bending* does: buttocks against
groin, chest against shoulder blades, face against the back of the head, toes against heels. The
mean curvature is extrinsic, but locally it changes little with the pose except at the joints.

Per shape: the mean curvature ``h = <A^-1 W X, n> / 2`` (cotan stiffness ``W``, lumped masses ``A``,
vertex normals ``n``) times ``sqrt(area)`` (unitless), smoothed by the heat kernel on the first 100
eigenpairs at ``T`` times ``t_i`` shared by both shapes (``1 / lambda_k`` of the source for ``k`` from
5 to 100, geometric); per sample, the ``T`` smoothed values, each column divided by its root mean
square over both shapes. For a sampled map ``q``: ``mc`` = mean squared difference of matched
samples over that of random sample pairs, and ``mc_lo`` / ``mc_hi`` on the coarse / fine half of the
times. The coarse errors ``e`` come from results/auto_flip_scores.jsonl (as in auto_local_scores.py).

    python benchmarks/auto_curv_scores.py OUT.jsonl [--limit N]
    python benchmarks/auto_local_report.py OUT.jsonl      # the rule tables (keys mc, mc_lo, mc_hi)
"""

from __future__ import annotations

import argparse

import numpy as np
from auto_local_scores import run_study

TIMES = 6


def smoothed_curvature(shape, idx: np.ndarray, times: np.ndarray, k: int = 100) -> np.ndarray:
    """``(len(idx), len(times))``: heat-smoothed unitless mean curvature at the vertices ``idx``."""
    W, A = shape.laplacian
    X = np.asarray(shape.vertices, float)
    a = A.diagonal()
    h = 0.5 * np.einsum("ij,ij->i", (W @ X) / a[:, None], shape.normals) * np.sqrt(shape.area)
    evals, phi = shape.eigenbasis(k)
    coef = phi.T @ (shape.mass * h)
    return phi[idx] @ (np.exp(-np.outer(evals, times)) * coef[:, None])


def residual(dM: np.ndarray, dN: np.ndarray, q: np.ndarray) -> float:
    """Mean squared difference of matched samples over that of all (target, source) sample pairs."""
    ref = (dN**2).sum(1).mean() + (dM**2).sum(1).mean() - 2.0 * dN.mean(0) @ dM.mean(0)
    return float(((dN - dM[q]) ** 2).sum(1).mean() / max(ref, 1e-300))


def make_scorer(M, N, pair):
    """The q -> scores function of one pair (module docstring)."""
    eM = M.eigenbasis(100)[0]
    times = 1.0 / eM[np.unique(np.geomspace(5, 99, TIMES).astype(int))]
    dM, dN = smoothed_curvature(M, pair.idx_M, times), smoothed_curvature(N, pair.idx_N, times)
    s = np.sqrt((dM**2).mean(0) + (dN**2).mean(0)) + 1e-300
    dM, dN = dM / s, dN / s
    half = dM.shape[1] // 2

    def score(q: np.ndarray) -> dict:
        return {"mc": residual(dM, dN, q), "mc_lo": residual(dM[:, half:], dN[:, half:], q),
                "mc_hi": residual(dM[:, :half], dN[:, :half], q)}

    return score


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    run_study(args.out, args.limit, make_scorer, ("mc", "mc_hi"))


if __name__ == "__main__":
    main()
