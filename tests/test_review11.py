"""Edge inputs of today's automatic search and partial detection (review of round 11).

Each test failed before its fix: a mesh of fewer vertices than the search's coarse basis size
crashed the search; a partial pair matched with ``partial="off"`` crashed the search's confidence
probe (its IFM* re-detected the part and returned a map in the part's convention).
"""

import warnings

import numpy as np
from meshes import icosphere, permuted_copy

from corrkit.pipeline import initial_map
from corrkit.shape import Shape


def test_search_on_a_mesh_with_fewer_vertices_than_its_coarse_basis_size():
    # 42 vertices: the coarse ZoomOut's k_end (50) exceeds the eigenpairs the mesh has
    V, F = icosphere(1)
    V2, F2, perm = permuted_copy(V, F, seed=1)
    M, N = Shape(V, F, "a"), Shape(V2, F2, "b")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # descriptor_k fitted to the 42 vertices
        init = initial_map(M, N, None, "fmap", {})
    search = init.info["search"]
    assert 0 <= search["selected"] < len(search["candidates"])
    assert np.all(np.isfinite(init.C))


def test_the_confidence_probe_matches_a_partial_pair_as_complete_when_partial_is_off(cut_pair):
    full, part, kept, D, lm = cut_pair
    init = initial_map(part, full, None, "fmap", {"partial": "off"})
    assert init.info["partial"] is None
    record = init.info["search"]["confidence"]
    assert record["refined"] and all(0.0 <= v <= 1.0 for v in record["confidence"])
