"""Core side of round 15's walk through the app (docs/studies/user15.md): a landmark on a vertex of
a piece dropped at load is left out with a warning, in the library and in ``corrkit match``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest


def _torus_with_debris(tmp_path):
    from app_fixtures import _write_off, torus

    V, F = torus()
    n = len(V)
    debris = np.array([[5.0, 5.0, 5.0], [5.01, 5.0, 5.0], [5.0, 5.01, 5.0], [5.0, 5.0, 5.01]])
    tet = n + np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    src, tgt = tmp_path / "src.off", tmp_path / "tgt.off"
    _write_off(src, V, F)
    _write_off(tgt, np.vstack([V * [1.25, 1, 1], debris]), np.vstack([F, tet]))
    return src, tgt, n


def test_a_landmark_on_a_dropped_piece_is_left_out_with_a_warning(tmp_path):
    from corrkit.landmarks import LandmarkWarning, drop_landmarks_on_removed_vertices
    from corrkit.shape import Shape

    src, tgt, n = _torus_with_debris(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        source, target = Shape.load(src), Shape.load(tgt)
    # the dropped vertex stands for a kept one: kept, the landmark would pin that vertex instead
    assert target.removed[n + 1] and 0 <= target.file_to_clean[n + 1] < n
    pairs = np.array([[0, 0], [100, 100], [300, n + 1]])
    with pytest.warns(LandmarkWarning, match=f"landmark 3 left out: its target vertex {n + 2} is in a small piece"):
        kept, keep = drop_landmarks_on_removed_vertices(pairs, source, target, base=1)
    np.testing.assert_array_equal(kept, pairs[:2])
    np.testing.assert_array_equal(keep, [True, True, False])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        same, _ = drop_landmarks_on_removed_vertices(pairs[:2], source, target)  # nothing to say
    np.testing.assert_array_equal(same, pairs[:2])


def test_corrkit_match_leaves_out_a_landmark_on_a_dropped_piece(tmp_path, capsys):
    from corrkit.cli import main

    src, tgt, n = _torus_with_debris(tmp_path)
    lm = tmp_path / "lm.txt"
    lm.write_text(f"0 0\n100 100\n200 200\n300 {n + 1}\n")
    out = tmp_path / "map.txt"
    from corrkit.landmarks import LandmarkWarning

    with pytest.warns(LandmarkWarning, match=f"landmark 4 left out: its target vertex {n + 1} is in a small piece"):
        assert main(["match", str(src), str(tgt), "--landmarks", str(lm), "--refine", "nn", "--out", str(out)]) == 0
    assert "3 landmarks" in capsys.readouterr().err


def test_framing_directions_start_with_the_normal_and_keep_turning_about_up():
    from corrkit_app.camera import framing_directions

    normal = np.array([0.6, 0.0, 0.8])
    up = np.array([0.0, 1.0, 0.0])
    dirs = framing_directions(normal, up)
    np.testing.assert_allclose(dirs[0], normal)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    turned = np.array(dirs[1:9])
    np.testing.assert_allclose(turned @ up, 0.0, atol=1e-12)  # about the up axis: the same elevation
    angles = np.degrees(np.arccos(np.clip(turned @ normal, -1, 1)))
    np.testing.assert_allclose(angles, [30, 30, 60, 60, 90, 90, 120, 120], atol=1e-9)
    np.testing.assert_allclose(np.degrees(np.arcsin(np.array(dirs[9:]) @ up)), [40, -40], atol=1e-9)


def test_cleaned_landmarks_checks_range_drops_debris_and_translates():
    """The one path corrkit match and corrkit batch take from landmark file indices to cleaned ones."""
    import warnings

    from corrkit.landmarks import LandmarkError, LandmarkWarning, cleaned_landmarks

    class Loaded:  # file vertices 0..4; vertex 3 was in a dropped piece, the rest renumbered
        n_file_vertices = 5
        removed = np.array([False, False, False, True, False])
        file_to_clean = np.array([0, 1, 2, 2, 3])

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        landmarks, kept = cleaned_landmarks([[0, 4], [3, 1], [4, 2]], Loaded(), Loaded(), "lm.txt", one_based=True)
    assert landmarks.tolist() == [[0, 3], [3, 2]] and kept.tolist() == [True, False, True]
    assert [type(w.message) for w in caught] == [LandmarkWarning]
    assert "landmark 2 left out: its source vertex 4" in str(caught[0].message)  # quoted 1-based
    empty, none = cleaned_landmarks(np.zeros((0, 2), np.int64), Loaded(), Loaded())
    assert empty.shape == (0, 2) and none.shape == (0,)
    with pytest.raises(LandmarkError):
        cleaned_landmarks([[5, 0]], Loaded(), Loaded())
