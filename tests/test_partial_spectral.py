"""Start hypotheses from the full shape's symmetries (``benchmarks/partial_spectral.py``, a study).

An ellipsoid with three distinct axes has exactly seven non-trivial isometries, the sign flips of
the coordinates (the icosphere it is made of keeps them exactly: every flip is a vertex
permutation). Its low eigenfunctions are even or odd under each, so the sign search must find the
three reflections and nothing that is not one of the seven.
"""

from __future__ import annotations

import itertools
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from meshes import icosphere

from corrkit.shape import Shape

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture(scope="module")
def ellipsoid():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        V, F = icosphere(3)
        return Shape(V * np.array([3.0, 2.0, 1.0]), F, "ellipsoid")


def _displacement(shape, sigma, flip):
    """Mean distance (unit sqrt(area)) between ``V[sigma]`` and the coordinate flip of ``V``."""
    V = shape.vertices
    return float(np.linalg.norm(V[sigma] - V * flip, axis=1).mean() / np.sqrt(shape.area))


def test_the_ellipsoid_symmetries_are_found_and_nothing_else(ellipsoid):
    from partial_spectral import full_symmetries

    found = full_symmetries(ellipsoid)
    flips = [np.array(s) for s in itertools.product((1.0, -1.0), repeat=3) if min(s) < 0]
    assert len(found) == 7  # the point reflection, three half-turns and three reflections
    for name, sigma, dist in found:
        assert dist < 0.08
        assert min(_displacement(ellipsoid, sigma, f) for f in flips) < 0.05, name
    for f in ([-1.0, 1, 1], [1, -1.0, 1], [1, 1, -1.0]):  # the three reflections
        assert min(_displacement(ellipsoid, s, np.array(f)) for _, s, _ in found) < 0.05, f


def test_the_identity_and_repeats_are_left_out(ellipsoid):
    from partial_spectral import full_symmetries

    found = full_symmetries(ellipsoid)
    for _, sigma, _ in found:
        assert _displacement(ellipsoid, sigma, np.ones(3)) > 0.1
    for (_, a, _), (_, b, _) in itertools.combinations(found, 2):
        assert float(np.linalg.norm(ellipsoid.vertices[a] - ellipsoid.vertices[b], axis=1).mean()
                     / np.sqrt(ellipsoid.area)) > 0.05
