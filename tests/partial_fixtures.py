"""Fixtures for the partial-shape tests: the bumpy torus of ``tests/meshes.py`` cut by a plane.

The torus has no intrinsic symmetry (800 vertices, mean edge length about 0.041 sqrt(area));
:func:`corrkit.derive.cut_by_plane` keeps 70 % of its area and the index map to the full shape
(the ground truth).
"""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bumpy_torus

from corrkit.shape import Shape


@pytest.fixture(scope="module")
def cut_pair():
    """``(full, part, kept, distances on full / sqrt(area), 4 landmark pairs [full, part])``."""
    from corrkit.derive import cut_by_plane
    from corrkit.geodesics import geodesic_solver

    V, F = bumpy_torus(40, 20)
    full = Shape(V, F, "full")
    Vc, Fc, kept = cut_by_plane(V, F, 0.7, seed=0)
    part = Shape(Vc, Fc, "part")
    D = geodesic_solver(full).distances(np.arange(full.n_vertices)) / np.sqrt(full.area)
    on_part = np.random.default_rng(0).choice(len(kept), 4, replace=False)
    return full, part, kept, D, np.stack([kept[on_part], on_part], axis=1)
