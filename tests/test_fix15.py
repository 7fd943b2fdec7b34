"""Round 15 fixes in the library (docs/studies/fix15.md): defects earlier rounds left."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from corrkit.shape import Shape


@pytest.fixture
def bundle(mesh_pair):
    """A matching result of the torus pair with its exact map."""
    from corrkit.export import MatchBundle

    S, T = Shape.load(mesh_pair.source), Shape.load(mesh_pair.target)
    return MatchBundle(S, T, mesh_pair.perm.copy(), refiner="ifm")


def test_a_session_whose_ground_truth_file_is_gone_warns_and_keeps_the_map(bundle, tmp_path):
    """A ground-truth file gone since the load was dropped from the session without a word."""
    import shutil
    from dataclasses import replace

    from corrkit.session import SessionWarning, read_session, write_session

    gt = tmp_path / "gt.txt"
    shutil.copy(bundle.source.path.parent / "torus_gt.txt", gt)
    result = replace(bundle, ground_truth=(gt,))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_session(write_session(tmp_path / "a.json", result)).ground_truth == (gt.resolve(),)
    gt.unlink()
    with pytest.warns(SessionWarning, match="without its ground truth.*gt.txt no longer exists"):
        path = write_session(tmp_path / "b.json", result)
    s = read_session(path)
    assert s.ground_truth == () and np.array_equal(s.p2p_file, bundle.p2p_file())
