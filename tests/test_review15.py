"""Defects found by review15 in round 15's library changes (docs/studies/review15.md); each test fails
without its fix."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import pytest


def test_the_point_cloud_area_warning_does_not_round_its_ratio_up_to_the_threshold():
    # FAUST_r 012 (mesh) against 047 (its vertex cloud) are two subjects: the areas are 0.6462 and
    # 0.5787 (the cloud's Laplacian areas), 89.56 %, under AUTO_AREA_RATIO = 0.9, so the pair is
    # matched as complete with a ShapeWarning; it said "one shape has 90 % of the other's area",
    # which reads as the threshold itself, not under it.
    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality

    mesh = SimpleNamespace(area=0.6461769, is_point_cloud=False)
    cloud = SimpleNamespace(area=0.5786855, is_point_cloud=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert detect_partiality(mesh, cloud) is None
    (w,) = [c for c in caught if issubclass(c.category, ShapeWarning)]
    text = str(w.message)
    assert "89.5 % of the other's area" in text and "under 90 %" in text


@pytest.mark.parametrize(("ratio", "said"), [(0.5, "50.0 %"), (0.8999, "89.9 %")])
def test_the_point_cloud_area_warning_never_rounds_up_to_the_threshold(ratio, said):
    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        detect_partiality(SimpleNamespace(area=1.0, is_point_cloud=True),
                          SimpleNamespace(area=ratio, is_point_cloud=False))
    (w,) = [c for c in caught if issubclass(c.category, ShapeWarning)]
    assert f"one shape has {said} of the other's area" in str(w.message)
