"""The message for non-finite coordinates counts in the right number (user16: "1 points have NaN ...")."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit.errors import ShapeError
from corrkit.shape import Shape


@pytest.mark.parametrize("bad, words", [([17], "1 point has NaN or infinite coordinates (point 17, 0-based)"),
                                        ([3, 17], "2 points have NaN or infinite coordinates (point 3, 0-based)")])
def test_a_cloud_with_non_finite_points_is_refused_in_good_english(tmp_path, bad, words):
    P = np.random.default_rng(0).normal(size=(50, 3))
    P[bad, 1] = np.nan
    path = tmp_path / "scan.xyz"
    path.write_text("\n".join(" ".join(repr(float(c)) for c in row) for row in P) + "\n")
    with pytest.raises(ShapeError) as info:
        Shape.load(path)
    assert words in str(info.value)
