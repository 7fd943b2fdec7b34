"""Round 15: vertex clouds matched with neighbour pairs cut *before* the one rings (a study; not the product).

Runs ``benchmarks/point_clouds.py`` (``--variants vertices``) with
:func:`corrkit.pointcloud.surface_neighbours` replaced, so that every one ring, the normals' sign
propagation and the heat method's tangent gradients leave the cut pairs out (as pcpair10's
``cutting``):

- ``oracle``: the true shortcuts (mesh geodesic over 3 x the pair's length; ground truth: the
  ceiling of any detector, re-measured on today's construction with its agreement weights);
- ``detour``: pairs whose ends are over ``DETOUR`` x their distance apart in a graph of confident
  surface neighbours (:func:`detour_cut`; no ground truth).

    python benchmarks/pc15_cut_variants.py oracle --only 50-67,50-57 --variants vertices --partial off \
        --out benchmarks/results/pc15/cut_oracle.jsonl

Every other argument is ``point_clouds.py``'s. The records carry ``cut_variant``.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds  # noqa: E402

SHORTCUT = 3.0
#: The detour test: confident neighbours are the 6 nearest whose direction tilts by under 0.3 (sine)
#: against both tangent planes and whose unsigned normals agree to over 0.9; a pair is cut when its
#: ends are over DETOUR x their distance apart in that graph (and in the same piece of it).
DETOUR = 5.0


def _key(P: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(P, dtype=np.float64).tobytes()).hexdigest()


def detour_cut(P: np.ndarray, N: np.ndarray, idx: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """``(n, k)`` bool: the pairs ``(i, idx[i, j])`` that the detour test cuts (module docstring)."""
    from scipy.sparse.csgraph import connected_components, dijkstra

    from corrkit.pointcloud import knn, unit_normals

    N = unit_normals(N)
    n = len(P)
    d6, i6 = knn(P, 6)
    E = (P[i6] - P[:, None]) / np.maximum(d6, 1e-300)[..., None]
    tilt = np.maximum(np.abs(np.einsum("nkd,nd->nk", E, N)), np.abs(np.einsum("nkd,nkd->nk", E, N[i6])))
    sure = (tilt < 0.3) & (np.abs(np.einsum("nd,nkd->nk", N, N[i6])) > 0.9)
    G = sp.coo_matrix((d6[sure], (np.repeat(np.arange(n), 6)[sure.ravel()], i6[sure])), shape=(n, n)).tocsr()
    G = G.maximum(G.T)
    labels = connected_components(G, directed=False)[1]
    limit = DETOUR * float(dist.max())
    cut = np.zeros(idx.shape, dtype=bool)
    for s in range(0, n, 500):
        rows = np.arange(s, min(n, s + 500))
        Dg = dijkstra(G, indices=rows, limit=limit)
        cut[rows] = Dg[np.arange(len(rows))[:, None], idx[rows]] > DETOUR * dist[rows]
    return cut & (labels[:, None] == labels[idx])


def use_variant(name: str) -> None:
    """Replace corrkit.pointcloud.surface_neighbours for this process by the variant ``name``."""
    from corrkit import pointcloud

    original = pointcloud.surface_neighbours
    shape_of = {_key(ic.load_shape(i).vertices): i for i in range(80)}  # training shapes only
    evaluator = ic.Evaluator()
    detours: dict[tuple[str, int], np.ndarray] = {}

    def variant(P, normals, k, max_tilt=None):
        dist, idx, keep = original(P, normals, k, max_tilt)
        key = _key(P)
        if key not in shape_of:
            return dist, idx, keep
        if name == "oracle":
            D = evaluator.distances(shape_of[key])
            return dist, idx, keep & ~(D[np.arange(len(P))[:, None], idx] > SHORTCUT * dist)
        if name == "detour":
            if (key, k) not in detours:
                detours[(key, k)] = detour_cut(np.asarray(P, dtype=np.float64), normals, idx, dist)
            return dist, idx, keep & ~detours[(key, k)]
        raise ValueError(name)

    pointcloud.surface_neighbours = variant


def main() -> None:
    name, rest = sys.argv[1], sys.argv[2:]
    use_variant(name)
    original_run_pair = point_clouds.run_pair

    def run_pair(*a, **kw):
        rec = original_run_pair(*a, **kw)
        rec["cut_variant"] = name
        return rec

    point_clouds.run_pair = run_pair
    point_clouds.main(rest)


if __name__ == "__main__":
    main()
