"""The partial-refiner variants of the training study (``benchmarks/partial_variants.py``; they lost
on FAUST_r training cuts, see docs/studies/point_clouds.md): their unbalanced Sinkhorn and ratio re-reading
do what the study says they do, so its figures measure those methods.

The shape is the bumpy torus of ``tests/meshes.py`` cut by a plane to 70 % (as ``test_partial.py``).
"""

from __future__ import annotations

import sys
import warnings
from collections import deque
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import partial_variants as pv  # noqa: E402

from corrkit.maps import nearest_neighbors  # noqa: E402
from corrkit.sinkhorn import fast_sinkhorn_filter, knn_support, sinkhorn  # noqa: E402


def test_unbalanced_sinkhorn_tends_to_the_balanced_plan_and_relaxes_only_the_side_asked():
    """Exponent 1 - 1e-9 gives the balanced plan of corrkit.sinkhorn; exponent 0.5 on the columns
    keeps the row marginals exact and lets the column sums leave ``b``."""
    rng = np.random.default_rng(3)
    X, Y = rng.normal(size=(200, 4)), rng.normal(size=(250, 4))
    b = rng.uniform(0.1, 1.0, 250)
    s = knn_support(X, Y, 10)
    balanced = sinkhorn(s, None, b, 0.05, True, 300)
    near = pv.unbalanced_sinkhorn(s, None, b, 0.05, 300, relax_b=1 - 1e-9)
    assert abs(balanced.plan() - near.plan()).sum() < 1e-6
    relaxed = pv.unbalanced_sinkhorn(s, None, b, 0.05, 300, relax_b=0.5).plan()
    np.testing.assert_allclose(np.asarray(relaxed.sum(1)).ravel(), 1 / 200, rtol=1e-9)
    assert np.abs(np.asarray(relaxed.sum(0)).ravel() - b / b.sum()).sum() > 0.1
    with pytest.raises(ValueError):
        pv.unbalanced_sinkhorn(s, relax_a=0.0)


def test_relaxed_columns_ignore_a_misleading_marginal_and_tend_to_nearest_neighbour():
    """A column marginal with almost no mass on the true matches drags the balanced plan off them; a
    strongly relaxed one (exponent 0.05) keeps the nearest neighbours."""
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(300, 3))
    X = Y[:150] + 0.01 * rng.normal(size=(150, 3))
    b = np.where(np.arange(300) < 150, 1e-3, 1.0)
    nn = nearest_neighbors(X, Y)
    balanced = fast_sinkhorn_filter(X, Y, 10, 0.05, 100, b=b)
    relaxed = pv.RelaxedSolver("sinkhorn", "adjoint", 10, 0.05, 100, relax_source=0.05).match(X, Y, None, b)
    assert (balanced == nn).mean() < 0.8
    assert (relaxed == nn).mean() > 0.95


def _final(full, part, lm, ratio, **variant):
    from corrkit.partial import Partiality
    from corrkit.partial_init import geodesic_initial_map

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        init = geodesic_initial_map(full, part, lm, Partiality("target", ratio), 30, estimate_ratio=False)
        return deque(pv.variant_ifm(full, part, init, "target", ratio, **variant), maxlen=1)[0]


def test_the_default_variant_is_the_products_ifm(cut_pair):
    from corrkit.ifm import ifm_refiner
    from corrkit.partial import Partiality
    from corrkit.partial_init import geodesic_initial_map

    full, part, kept, D, lm = cut_pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        init = geodesic_initial_map(full, part, lm, Partiality("target", 0.7), 30, estimate_ratio=False)
        # the product's IFM loop; the re-match along the cut after it (partial_boundary) is not a loop variant
        product = deque(ifm_refiner(full, part, init, partial="target", partial_ratio=0.7, partial_boundary=False),
                        maxlen=1)[0]
    np.testing.assert_array_equal(_final(full, part, lm, 0.7).p2p, product.p2p)


def test_a_ratio_given_15_percent_too_small_is_read_again_off_the_map(cut_pair):
    """With the ratio 0.85 x 0.70 kept, IFM drags the part onto too small a region (error over half an
    edge length); re-read at every step it ends at 0.70 plus the margin, within a fifth of an edge."""
    from corrkit.partial_init import RATIO_MARGIN

    full, part, kept, D, lm = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    wrong = 0.85 * 0.7
    kept_ratio = _final(full, part, lm, wrong)
    assert D[kept, kept_ratio.p2p].mean() > 0.5 * edge
    reread = _final(full, part, lm, wrong, reratio=1)
    assert abs(reread.info["partial_ratio"] - 0.7 * (1 + RATIO_MARGIN)) < 0.03
    assert D[kept, reread.p2p].mean() < 0.2 * edge, (D[kept, reread.p2p].mean(), edge)
    upward = _final(full, part, lm, 0.9, reratio=1, upward=True)  # too large: re-read, but not below 0.9
    assert upward.info["partial_ratio"] >= 0.9
