"""The source region a map leaves without a counterpart (:func:`corrkit.partial.source_without_counterpart`),
checked on a cut of a shape against itself, where the cut-away region is known exactly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from meshes import bumpy_torus

from corrkit.derive import cut_by_plane
from corrkit.partial import source_without_counterpart


@pytest.fixture(scope="module")
def self_cut():
    """``(V, F, kept, adjacency)``: the bumpy torus (800 vertices) and its cut to 70 % of the area."""
    V, F = bumpy_torus(40, 20)
    _, _, kept = cut_by_plane(V, F, 0.7, seed=0)
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(len(V), len(V)))
    return V, F, kept, ((A + A.T) > 0).tocsr()


def rings(adjacency, seeds: np.ndarray) -> np.ndarray:
    """Edge-ring distance of every vertex from ``seeds`` (breadth first; inf where unreachable)."""
    n = adjacency.shape[0]
    out = np.full(n, np.inf)
    out[seeds] = 0
    front, k = np.zeros(n, bool), 0
    front[seeds] = True
    while front.any():
        k += 1
        front = (adjacency @ front.astype(float) > 0) & ~np.isfinite(out)
        out[front] = k
    return out


def test_a_cut_against_itself_greys_the_cut_away_region_up_to_two_rings(self_cut):
    V, _, kept, adj = self_cut
    away = np.ones(len(V), bool)
    away[kept] = False
    grey = source_without_counterpart(kept, V)  # the exact map of the part: part vertex k -> kept[k]
    assert not grey[kept].any()  # nothing that has a counterpart is greyed
    from_part = rings(adj, kept)
    assert grey[away & (from_part >= 3)].all()  # the tolerance: a band of 2 rings along the cut
    assert grey.sum() >= 0.5 * away.sum()


def test_a_noisy_map_of_the_part_still_greys_the_cut_away_region(self_cut):
    # half the part's vertices go to a random neighbour of their true vertex: the image has holes
    V, _, kept, adj = self_cut
    rng = np.random.default_rng(1)
    p2p = kept.copy()
    for t in np.flatnonzero(rng.random(len(kept)) < 0.5):
        p2p[t] = rng.choice(adj.indices[adj.indptr[p2p[t]]:adj.indptr[p2p[t] + 1]])
    assert len(np.unique(p2p)) < 0.8 * len(kept)
    away = np.ones(len(V), bool)
    away[kept] = False
    grey = source_without_counterpart(p2p, V)
    assert grey[kept].sum() <= 0.01 * len(kept)
    assert grey[away & (rings(adj, kept) >= 4)].all()


def test_a_complete_map_and_an_empty_one():
    V, _ = bumpy_torus(20, 10)
    assert not source_without_counterpart(np.arange(len(V))[::-1], V).any()
    assert source_without_counterpart(np.full(10, -1), V).all()
    # -1 entries (a partial source) are not part of the image
    p2p = np.r_[np.arange(len(V)), -np.ones(5, np.int64)]
    assert not source_without_counterpart(p2p, V).any()
