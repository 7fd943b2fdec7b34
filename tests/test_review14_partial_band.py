"""The boundary re-match on a partial target in two pieces, one too small for an anchor (review14)."""

from __future__ import annotations

import warnings

import numpy as np
from meshes import grid

from corrkit.partial_band import boundary_rematch
from corrkit.shape import Shape


def test_a_piece_no_anchor_reaches_keeps_its_matches():
    """The unit square's grid (41 x 41) as the full shape; the part is its left 60 % and a 0.1 x 0.1 island,
    all within the band of its cut, so no anchor lies in it and every geodesic distance from an anchor
    to it is infinite. The re-match computed ``(d - inf) / inf`` = NaN costs there and moved each of the
    island's 25 vertices to the first candidate in its window (0.1 away), with a RuntimeWarning; they
    must keep their matches (the identity here), and the big piece is re-matched as before."""
    V, F = grid(41, 41)
    full = Shape(V, F, "square")
    c = V[F].mean(1)
    island = (c[:, 0] > 0.8) & (c[:, 0] < 0.9) & (c[:, 1] > 0.8) & (c[:, 1] < 0.9)
    Fp = F[(c[:, 0] < 0.6) | island]
    kept = np.unique(Fp)
    remap = np.full(len(V), -1)
    remap[kept] = np.arange(len(kept))
    part = Shape(V[kept], remap[Fp], "two pieces")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out, count = boundary_rematch(part, full, kept, part.area / full.area)
    on_island = V[kept][:, 0] > 0.75
    assert on_island.sum() == 25
    assert np.array_equal(out[on_island], kept[on_island])
    assert count > 0 and np.linalg.norm(V[out] - V[kept], axis=1).max() < 0.05


def test_the_boundary_rematch_stops_at_a_cancel():
    """The step runs after IFM's last step, inside the refiner (about 1 s a FAUST_r cut, two geodesic
    solvers and a search per band vertex), with no checkpoint: a re-match's Cancel or a new edit waited
    for it. Within a cancelled :func:`corrkit.cancel.cancellable` block it must stop."""
    import pytest

    from corrkit.cancel import cancellable
    from corrkit.errors import CancelledError

    V, F = grid(21, 21)
    full = Shape(V, F, "square")
    Fp = F[V[F].mean(1)[:, 0] < 0.6]
    kept = np.unique(Fp)
    remap = np.full(len(V), -1)
    remap[kept] = np.arange(len(kept))
    part = Shape(V[kept], remap[Fp], "part")
    with cancellable(lambda: True), pytest.raises(CancelledError):
        boundary_rematch(part, full, kept, part.area / full.area)
