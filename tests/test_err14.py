"""err14: the app's errors against ground truth, with the distance rows kept per ground truth
(``corrkit_app.geodesic``): the same values as the per-map path, great-circle distances on a sphere,
a cancelled fill that resumes (docs/studies/err14.md)."""

from __future__ import annotations

import numpy as np
import pytest
from test_evaluation import icosphere

from corrkit.shape import Shape


@pytest.fixture
def geo():
    import corrkit_app.geodesic as geo

    geo._tables.clear()
    return geo


def _sphere(level: int = 3) -> Shape:
    V, F = icosphere(level)
    return Shape(V, F, name="sphere")


def test_kept_rows_give_the_per_map_values_bit_for_bit_on_a_sphere(geo):
    S = _sphere(3)
    rng = np.random.default_rng(1)
    gs = rng.integers(0, S.n_vertices, 400)  # repeated source vertices, more than one chunk
    gt = rng.permutation(S.n_vertices)[:400]
    for _ in range(3):  # the first map fills the table, the next ones look it up
        p2p = rng.integers(0, S.n_vertices, S.n_vertices)
        p2p[rng.integers(0, S.n_vertices, 20)] = -1  # a partial map: NaN rows
        old = geo.map_errors_per_map(S, gs, gt, p2p)
        new = geo.map_errors(S, gs, gt, p2p)
        assert np.array_equal(old, new, equal_nan=True)
        assert np.isnan(new).sum() == (p2p[gt] < 0).sum() > 0
    assert geo.table_for(S, gs).filled == len(np.unique(gs))


def test_kept_rows_give_the_per_map_values_on_the_sample_pair(geo):
    from corrkit.ground_truth import read_ground_truth
    from corrkit.samples import sample_pair

    files = sample_pair()
    S, T = Shape.load(files["source"]), Shape.load(files["target"])
    gs, gt = read_ground_truth([files["gt"]], S, T)
    gs, gt = S.file_to_clean[gs], T.file_to_clean[gt]
    rng = np.random.default_rng(2)
    for p2p in (rng.integers(0, S.n_vertices, T.n_vertices), rng.integers(0, S.n_vertices, T.n_vertices)):
        assert np.array_equal(geo.map_errors_per_map(S, gs, gt, p2p), geo.map_errors(S, gs, gt, p2p))


def test_errors_on_a_sphere_are_great_circle_distances(geo):
    """Unit icosphere (2,562 vertices): error * sqrt(area) against arccos(p.q), within the bounds of
    ``test_evaluation.test_heat_geodesics_on_unit_sphere`` (mean 0.02, max 0.05)."""
    S = _sphere(4)
    V = S.vertices
    rng = np.random.default_rng(3)
    gs = rng.integers(0, S.n_vertices, 300)
    gt = rng.integers(0, S.n_vertices, 300)
    p2p = rng.integers(0, S.n_vertices, S.n_vertices)
    measured = geo.map_errors(S, gs, gt, p2p) * np.sqrt(S.area)
    exact = np.arccos(np.clip(np.einsum("kd,kd->k", V[gs], V[p2p[gt]]), -1, 1))
    err = np.abs(measured - exact)
    print(f"mean {err.mean():.4f}, max {err.max():.4f}")
    assert err.mean() < 0.02 and err.max() < 0.05


def test_a_cancelled_fill_keeps_its_chunks_and_the_next_call_goes_on(geo):
    S = _sphere(3)
    gs = np.arange(0, S.n_vertices, 3)  # 214 sources: 4 chunks
    gt = np.arange(len(gs))
    p2p = np.arange(S.n_vertices)[::-1].copy()
    calls = []

    def cancel_after_two(fraction: float) -> None:
        calls.append(fraction)
        if len(calls) == 2:
            raise KeyboardInterrupt  # (any exception: a task's cancel)

    with pytest.raises(KeyboardInterrupt):
        geo.map_errors(S, gs, gt, p2p, progress=cancel_after_two)
    table = geo.table_for(S, gs)
    assert table.filled == 128
    assert np.array_equal(geo.map_errors(S, gs, gt, p2p), geo.map_errors_per_map(S, gs, gt, p2p))


def test_a_picked_point_and_a_table_too_large_leave_the_kept_table_alone(geo, monkeypatch):
    S = _sphere(3)
    gs, gt = np.arange(100), np.arange(100)
    p2p = np.arange(S.n_vertices)
    geo.map_errors(S, gs, gt, p2p)
    table = geo.table_for(S, gs)
    geo.map_errors(S, [5], [7], p2p, remember=False)  # the picked point
    assert geo.table_for(S, gs) is table
    monkeypatch.setattr(geo, "TABLE_BYTES", 8 * S.n_vertices * 10)
    big = np.arange(50)
    assert geo.table_for(S, big) is None  # too large: computed per map, the kept table stays
    assert np.array_equal(geo.map_errors(S, big, big, p2p), geo.map_errors_per_map(S, big, big, p2p))
    assert geo._tables[S] is table


@pytest.mark.parametrize("chunk", [64, 7])
def test_both_paths_give_the_same_errors_at_any_chunk_and_the_table_is_kept_at_it(geo, chunk):
    """fix15: the table was used only when ``chunk == 64`` (the literal of its own default), so another
    chunk silently computed every map afresh; now the table is kept with the chunk it was filled by."""
    S = _sphere(3)
    rng = np.random.default_rng(4)
    gs = rng.integers(0, S.n_vertices, 300)
    gt = rng.permutation(S.n_vertices)[:300]
    for _ in range(2):
        p2p = rng.integers(0, S.n_vertices, S.n_vertices)
        kept = geo.map_errors(S, gs, gt, p2p, chunk=chunk)
        assert np.array_equal(kept, geo.map_errors_per_map(S, gs, gt, p2p, chunk=chunk))
        assert np.array_equal(kept, geo.map_errors(S, gs, gt, p2p, chunk=chunk, remember=False))
    assert geo._tables[S].chunk == chunk and geo.table_for(S, gs, chunk) is geo._tables[S]
