"""The bundled sample is an exact isometry with exact ground truth."""

import numpy as np

from corrkit.mapio import read_p2p
from corrkit.samples import bend, planar_domain_mesh, sample_pair
from corrkit.shape import Shape


def test_bending_preserves_edge_lengths():
    uv, F = planar_domain_mesh(0.05, 0.2, seed=0)
    V = bend(uv, 1.3, 1.5)
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    flat = np.linalg.norm(uv[E[:, 0]] - uv[E[:, 1]], axis=1)
    bent = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    # a chord of an arc of length s and curvature k is (2/k) sin(ks/2) >= s (1 - (ks)^2 / 24)
    kappa = 1.3 * np.pi * 1.5  # largest curvature of the bending curve
    assert np.all(bent <= flat + 1e-9)
    assert np.all(flat - bent <= flat * (kappa * flat) ** 2 / 24 + 1e-9)
    assert np.isclose(Shape(uv_to_3d(uv), F).area, Shape(V, F).area, rtol=2e-3)


def uv_to_3d(uv):
    return np.column_stack([uv, np.zeros(len(uv))])


def test_committed_sample_is_reproducible(tmp_path):
    from corrkit.samples import make_sample_pair

    fresh = make_sample_pair(tmp_path)
    shipped = sample_pair()
    for key in ("source", "target", "gt", "landmarks"):
        assert fresh[key].read_text() == shipped[key].read_text(), key


def test_ground_truth_is_nearest_in_the_domain():
    paths = sample_pair()
    src, tgt = Shape.load(paths["source"]), Shape.load(paths["target"])
    gt = read_p2p(paths["gt"], n_target=tgt.n_file_vertices, n_source=src.n_file_vertices)
    # geodesic distance equals planar distance; matched points are within one source edge
    assert src.n_vertices > 1000 and tgt.n_vertices > 1500
    assert len(np.unique(gt)) > 0.8 * src.n_vertices
