"""Normal orientation at contacts: the outside vote, and a *facing* rule for the points it leaves
undecided.

Where two parts touch, the outside vote (``corrkit.orientation.exterior_votes``) cannot decide:
both probes along the normal end inside. Those points take their signs from decided surface
neighbours, including neighbours on the other part, which face the opposite way. The facing rule:
a decided neighbour ``j`` that ``i`` lies in front of (``(p_i - p_j) . n_j > beta |p_i - p_j|``,
with nearly parallel unoriented normals) is on the other part, so it votes for the opposite sign.

Measured: the fraction of points whose sign disagrees with the mesh's vertex normal.

    python benchmarks/point_cloud_orientation_study.py --shapes 0,7,14,57,66,67 \
        --out benchmarks/results/point_cloud_orientation_study.jsonl
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def facing_normals(P: np.ndarray, beta: float | None, parallel: float = 0.7, k: int = 12) -> np.ndarray:
    """:func:`corrkit.orientation.estimate_normals` with the facing rule at ``beta`` (None: without)."""
    from corrkit import orientation
    from corrkit import pointcloud as pc

    P = np.asarray(P, dtype=np.float64)
    _, idx = pc.knn(P, k)
    nb = np.concatenate([P[:, None, :], P[idx]], axis=1)
    X = nb - nb.mean(axis=1, keepdims=True)
    normals = np.linalg.eigh(np.einsum("nki,nkj->nij", X, X))[1][:, :, 0]
    _, _, keep = pc.surface_neighbours(P, normals, k)
    N = orientation.orient_normals(P, normals, idx, penalty=np.where(keep, 0.0, 10.0))
    vote = orientation.exterior_votes(P, N)
    if np.mean(vote != 0) < orientation.CLOSED_FRACTION:
        return N
    dots = np.einsum("nd,nkd->nk", N, N[idx])
    same = np.sign(dots) * keep
    D = P[:, None, :] - P[idx]  # p_i - p_j
    front = np.einsum("nkd,nkd->nk", D, N[idx]) / np.maximum(np.linalg.norm(D, axis=2), 1e-300)

    def votes(v: np.ndarray) -> np.ndarray:
        if beta is None:
            return same * v[idx]
        facing = (front * v[idx] > beta) & (np.abs(dots) > parallel)  # i in front of j's oriented normal
        return np.where(facing, -1.0, 1.0) * same * v[idx]

    raw = vote != 0
    for _ in range(3):  # the majority passes as in the product; the rule only for undecided points
        vote = np.where(raw, np.sign(vote + (same * vote[idx]).sum(axis=1)), np.sign(vote + votes(vote).sum(axis=1)))
    for _ in range(50):
        undecided = vote == 0
        if not undecided.any():
            break
        new = np.sign(votes(vote).sum(axis=1))
        if not (new[undecided] != 0).any():
            break
        vote[undecided] = new[undecided]
    vote[vote == 0] = 1.0
    return N * vote[:, None]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="0,7,14,57,66,67")
    ap.add_argument("--betas", default="none,0.1,0.2,0.3")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from corrkit.geometry import vertex_normals

    for s in map(int, args.shapes.split(",")):
        mesh = ic.load_shape(s)
        Nm = vertex_normals(mesh.vertices, mesh.faces)
        for b in args.betas.split(","):
            N = facing_normals(mesh.vertices, None if b == "none" else float(b))
            rec = {"shape": s, "beta": b, "flipped": float(np.mean(np.einsum("nd,nd->n", N, Nm) < 0))}
            ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
