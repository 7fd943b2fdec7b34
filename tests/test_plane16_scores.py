"""The keep-start study's statistics (``benchmarks/plane16_scores.py``, round 16) on maps whose answer is known."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture(scope="module")
def grid():
    """A flat 31 x 21 grid over [-1.5, 1.5] x [-1, 1] and its mirror y -> -y (a vertex permutation)."""
    from corrkit.shape import Shape

    xs, ys = np.meshgrid(np.linspace(-1.5, 1.5, 31), np.linspace(-1, 1, 21))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange(xs.size).reshape(xs.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    mirror = np.empty(xs.size, np.int64)
    mirror[idx.ravel()] = idx[::-1].ravel()
    return Shape(V, F, "grid"), mirror


def test_the_identity_has_no_residual_and_a_fold_has_gross_ones(grid):
    """The identity keeps every distance exactly: distortion 0, no gross pair, no gross area. The
    mirror image is an isometry: its distortion is near 0 too (the score cannot see mirror images).
    A fold (the half y < 0 sent onto its mirror image in y > 0) keeps distances within each half but
    not across: gross residuals, on a large share of the area."""
    from plane16_scores import GROSS, residual_scores

    from corrkit.partial_select import MapDistortion

    shape, mirror = grid
    scorer = MapDistortion(shape, shape)
    unit = float(np.sqrt(shape.area))
    ident = residual_scores(scorer, np.arange(shape.n_vertices), unit)
    assert ident["distortion"] == pytest.approx(0.0, abs=1e-12)
    assert ident["distortion"] == pytest.approx(scorer(np.arange(shape.n_vertices)), abs=1e-12)
    assert all(ident[f"pairs_{g}"] == 0 and ident[f"area_{g}"] == 0 for g in GROSS)
    assert residual_scores(scorer, mirror, unit)["distortion"] < 0.02
    fold = np.where(shape.vertices[:, 1] < 0, mirror, np.arange(shape.n_vertices))
    folded = residual_scores(scorer, fold, unit)
    assert folded["distortion"] > 0.1
    assert folded["distortion"] == pytest.approx(scorer(fold), rel=1e-12)  # the product's score, same residuals
    assert folded["area_0.05"] > 0.3 and folded["pairs_0.1"] > 0.1
