"""Round 14 fixes (docs/studies/fix14.md): defects that rounds 12-13's reviews noticed and left (core, CLI, batch)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from meshes import icosphere

from corrkit.errors import MapError
from corrkit.shape import Shape


@pytest.fixture(scope="module")
def uneven_pair():
    """Two spheres of different vertex counts (162 and 642), so swapped .vts files fit the other way round."""
    V, F = icosphere(2)
    W, G = icosphere(3)
    return Shape(V, F, "small"), Shape(W, G, "big")


def _vts(path, rows_0_based) -> str:
    np.savetxt(path, np.asarray(rows_0_based) + 1, fmt="%d")
    return str(path)


def _three_messages(paths, source, target) -> list[str]:
    """The message of the CLI's, the app's and batch's ground-truth readers for the same files."""
    from corrkit.batch_tasks import PairJob, _ground_truth
    from corrkit.cli_match import _read_ground_truth
    from corrkit_app.files import read_ground_truth

    texts = []
    for read in (lambda: _read_ground_truth(argparse.Namespace(gt=paths, gt_one_based=False), source, target),
                 lambda: read_ground_truth(paths, source, target)):
        with pytest.raises(MapError) as e:
            read()
        texts.append(e.value.problem)
    from corrkit.ground_truth import pair_vts_rows, read_vts_rows

    rows = pair_vts_rows(read_vts_rows(paths[0]), read_vts_rows(paths[1]), *paths)
    gt, problem = _ground_truth(PairJob("s", "t", "fmap", {}, "nn", {}, 1, gt=rows, gt_paths=tuple(paths)),
                                source, target)
    assert gt is None and problem
    texts.append(problem)
    return texts


def test_the_three_ground_truth_readers_say_the_same_about_swapped_vts_files(tmp_path, uneven_pair):
    """``corrkit match``, the app and ``corrkit batch`` each read two .vts files with their own messages; batch
    said 'ground truth refers to source vertex …' with no hint that the files were given the other way round."""
    small, big = uneven_pair
    lines = np.arange(150)
    s_vts, t_vts = _vts(tmp_path / "small.vts", lines), _vts(tmp_path / "big.vts", lines + 300)
    texts = _three_messages([t_vts, s_vts], small, big)  # the target's file first
    assert texts[0] == texts[1] and texts[0] in texts[2], texts
    assert "cannot belong to the loaded source mesh" in texts[0] and "line 1 names vertex 300" in texts[0]
    assert "other way round" in texts[2]


def test_one_vts_file_alone_gets_the_same_hint_in_corrkit_match_as_in_the_app(tmp_path, uneven_pair):
    """The app said 'a .vts file alone is not ground truth'; ``corrkit match --gt ONE.vts`` said the file has the
    wrong number of entries for a map."""
    from corrkit.cli_match import _read_ground_truth

    small, big = uneven_pair
    with pytest.raises(MapError) as e:
        _read_ground_truth(argparse.Namespace(gt=[_vts(tmp_path / "a.vts", np.arange(100))], gt_one_based=False),
                           small, big)
    assert "a .vts file alone is not ground truth" in str(e.value)


def test_the_shared_reader_returns_0_based_file_rows_of_both_kinds(tmp_path, uneven_pair):
    """Two .vts files (1-based) and one map file (0-based, -1 lines left out) give the same rows."""
    from corrkit.ground_truth import read_ground_truth

    small, big = uneven_pair
    target_rows = np.arange(0, big.n_file_vertices, 3)
    source_rows = target_rows % small.n_file_vertices
    gs, gt = read_ground_truth([_vts(tmp_path / "s.vts", source_rows), _vts(tmp_path / "t.vts", target_rows)],
                               small, big)
    np.testing.assert_array_equal(gs, source_rows)
    np.testing.assert_array_equal(gt, target_rows)
    dense = -np.ones(big.n_file_vertices, np.int64)
    dense[target_rows] = source_rows
    np.savetxt(tmp_path / "map.txt", dense, fmt="%d")
    gs2, gt2 = read_ground_truth([tmp_path / "map.txt"], small, big)
    np.testing.assert_array_equal(gs2, source_rows)
    np.testing.assert_array_equal(gt2, target_rows)
    with pytest.raises(MapError, match="has 10 lines but the source's s.vts has"):
        read_ground_truth([tmp_path / "s.vts", _vts(tmp_path / "short.vts", np.arange(10))], small, big)
