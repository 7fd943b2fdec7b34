"""Round 15: how well no-ground-truth shortcut detectors find the shortcuts today's filter keeps.

On each FAUST_r training vertex cloud (``--shapes``), the candidates are the 30 nearest pairs that the
product's tilt and agreement filters keep (estimated, globally oriented normals); the true shortcuts
among them have a mesh geodesic over 3 x their length. Printed per detector: how many kept true
shortcuts it cuts (recall) and how many other kept pairs (false cuts).

- ``two-sheet``: two quadrics fitted to a point's 20 nearest (heights along its normal, 2-means on
  the residual); the point is two-sheeted when one quadric's residual RMS exceeds 0.05 spacing, the
  two quadrics' is over 5 x smaller and they lie over 0.5 spacing apart; its pairs to the other
  group are cut;
- ``detour``: :func:`pc15_cut_variants.detour_cut` (the confident-neighbour graph, ``DETOUR`` x).

    python benchmarks/pc15_detector_recall.py --shapes 67,17,36,66,50,1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from pc15_cut_variants import detour_cut  # noqa: E402


def _design(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], -1)


def _fit(A: np.ndarray, h: np.ndarray, w: np.ndarray) -> np.ndarray:
    Aw = A * w[..., None]
    G = np.einsum("nmi,nmj->nij", Aw, A) + 1e-9 * np.eye(6)
    return np.linalg.solve(G, np.einsum("nmi,nm->ni", Aw, h)[..., None])[..., 0]


def two_sheet_cut(P: np.ndarray, N: np.ndarray, idx: np.ndarray, k: int = 20) -> np.ndarray:
    """``idx``-shaped bool: the pairs the two-sheet test cuts (module docstring)."""
    from corrkit.geometry import tangent_frames
    from corrkit.pointcloud import knn

    d, nb = knn(P, k)
    n = len(P)
    s = float(np.median(d[:, :6]))
    t1, t2 = tangent_frames(N)
    D = np.concatenate([np.zeros((n, 1, 3)), P[nb] - P[:, None]], 1)
    x, y = np.einsum("nkd,nd->nk", D, t1) / s, np.einsum("nkd,nd->nk", D, t2) / s
    h = np.einsum("nkd,nd->nk", D, N) / s
    A = _design(x, y)
    res1 = h - np.einsum("nmi,ni->nm", A, _fit(A, h, np.ones_like(h)))
    r1 = np.sqrt((res1 ** 2).mean(1))
    g = res1 > 0
    for _ in range(6):
        ca, cb = _fit(A, h, g.astype(float)), _fit(A, h, (~g).astype(float))
        ra = np.abs(h - np.einsum("nmi,ni->nm", A, ca))
        rb = np.abs(h - np.einsum("nmi,ni->nm", A, cb))
        g = ra < rb
    r2 = np.sqrt((np.minimum(ra, rb) ** 2).mean(1))
    sep = np.abs(np.einsum("nmi,ni->nm", A, ca - cb)).mean(1)
    flag = (r1 > 0.05) & (r1 / r2 > 5) & (sep > 0.5) & (np.minimum(g.sum(1), (~g).sum(1)) >= 7)
    other = np.zeros((n, n), dtype=bool)  # the study clouds have 5,000 points
    rows = np.repeat(np.arange(n), k)
    sel = (g[:, 1:] != g[:, :1]) & flag[:, None]
    other[rows[sel.ravel()], nb[sel]] = True
    other |= other.T
    return other[np.arange(n)[:, None], idx]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="67,17,36,66,50,1")
    args = ap.parse_args(argv)
    from corrkit.derive import vertex_cloud
    from corrkit.pointcloud import surface_neighbours
    from corrkit.shape import Shape

    ev = ic.Evaluator()
    print("| shape | kept pairs | kept true shortcuts | two-sheet: true / false cut | detour: true / false cut |")
    print("|---|---|---|---|---|")
    for i in (int(s) for s in args.shapes.split(",")):
        mesh = ic.load_shape(i)
        S = Shape(vertex_cloud(mesh.vertices), None, f"v{i}")
        P, N = S.vertices, S.normals
        dist, idx, keep = surface_neighbours(P, N, 30)
        keep &= np.einsum("nd,nkd->nk", N, N[idx]) >= 0
        true = ev.distances(i)[np.arange(len(P))[:, None], idx] > 3 * dist
        cells = []
        for cut in (two_sheet_cut(P, N, idx), detour_cut(P, N, idx, dist)):
            cells.append(f"{int((cut & keep & true).sum())} / {int((cut & keep & ~true).sum())}")
        print(f"| {i} | {int(keep.sum())} | {int((keep & true).sum())} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
