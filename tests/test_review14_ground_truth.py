"""The app's ground-truth reader when no line can be measured (review14)."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import grid

from corrkit.errors import MapError
from corrkit.shape import Shape


def test_a_ground_truth_without_a_measurable_line_is_refused_with_what_to_do(tmp_path):
    """A map file whose every line is -1 (no target vertex has a counterpart) was taken as ground truth
    of 0 rows ("Ground truth ... loaded (0 points)"); the error colours then failed with an IndexError
    (spread_index of no rows). It must be refused, saying why, with the pair untouched."""
    from corrkit_app.files import read_ground_truth

    V, F = grid(5, 5)
    source, target = Shape(V, F, "a"), Shape(V, F, "b")
    path = tmp_path / "none.txt"
    path.write_text("-1\n" * target.n_vertices)
    with pytest.raises(MapError, match="no line") as err:
        read_ground_truth([path], source, target)
    assert "nothing else changed" in str(err.value)
    path.write_text("".join(f"{i}\n" if i else "-1\n" for i in range(target.n_vertices)))
    gt = read_ground_truth([path], source, target)
    assert gt.n_rows == target.n_vertices - 1 and np.array_equal(gt.source, gt.target)
