"""Guards of partial matching: point-cloud pairs are not guessed to be partial, and tiny area ratios
cannot ask for thousands of eigenpairs."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from meshes import grid

from corrkit.errors import ShapeWarning
from corrkit.partial import MIN_RATIO, Partiality, detect_partiality
from corrkit.shape import Shape


def test_auto_still_detects_a_cut_mesh(cut_pair):
    full, part, *_ = cut_pair
    found = detect_partiality(full, part)
    assert found is not None and found.side == "target" and 0.6 < found.ratio < 0.8


@pytest.mark.parametrize("scale", [1.3, 2.0])
def test_auto_detects_the_cut_of_a_larger_body_by_its_boundary(cut_pair, scale):
    """A cut of a body larger than the complete shape can have more area than it (a tall person's
    partial scan against a small template): the boundary alone tells the part, on either side."""
    full, part, *_ = cut_pair
    big_part = Shape(part.vertices * scale, part.faces, "big part")
    assert big_part.area > 0.9 * full.area  # the area test alone would call the pair complete
    found = detect_partiality(full, big_part)
    assert found is not None and found.side == "target" and found.ratio == 1.0  # a start re-reads it
    found = detect_partiality(big_part, full)
    assert found is not None and found.side == "source"
    # two complete shapes of different sizes stay complete
    assert detect_partiality(full, Shape(full.vertices * scale, full.faces, "big full")) is None


def test_two_open_surfaces_of_different_outlines_are_not_told_apart_by_their_boundaries():
    """A square and a strip of the same area: the strip has more boundary (5 against 4 over the
    square root of the area), but neither is closed, so the boundary alone does not make a part."""
    Vs, Fs = grid(12, 12, 1.0, 1.0)
    Vr, Fr = grid(24, 6, 2.0, 0.5)
    square, strip = Shape(Vs, Fs, "square"), Shape(Vr, Fr, "strip")
    assert abs(square.area - strip.area) < 1e-9
    assert detect_partiality(square, strip) is None and detect_partiality(strip, square) is None


def test_auto_matches_a_point_cloud_pair_as_complete_and_says_how_to_ask(cut_pair):
    full, part, *_ = cut_pair
    cloud = Shape(part.vertices, None, "part cloud")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert detect_partiality(full, cloud) is None
    messages = [str(w.message) for w in caught if issubclass(w.category, ShapeWarning)]
    assert len(messages) == 1 and "partial=target" in messages[0] and "% of the other's area" in messages[0]
    named = detect_partiality(full, cloud, mode="target")  # the user's word is taken
    assert named is not None and named.side == "target" and 0.5 < named.ratio < 0.9


def test_a_complete_pair_of_equal_size_gives_no_warning(cut_pair):
    full, *_ = cut_pair
    cloud = Shape(full.vertices, None, "full cloud")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ShapeWarning)
        assert detect_partiality(full, cloud) is None


@pytest.mark.parametrize("ratio", [1e-3, 0.072, MIN_RATIO / 2])
def test_a_tiny_area_ratio_is_raised_so_the_full_basis_stays_small(ratio):
    p = Partiality("target", ratio)
    assert p.ratio == MIN_RATIO
    assert p.full_size(100) == int(np.ceil(100 / MIN_RATIO))
    assert Partiality("source", 1.5).ratio == 1.0
    assert Partiality("source", 0.7).full_size(100) == 143  # ratios in range are kept as given
