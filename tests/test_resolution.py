"""Resolution independence: a FAUST_r shape matched (IFM*, 500 samples) against remeshed copies of
itself at about 1k and 20k vertices keeps a small geodesic error. The copies are made here with
pymeshlab (decimation; Loop subdivision then decimation), so their vertices are not the original
ones; the ground truth of a copy's vertex is the original vertex nearest to it."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit.datasets import datasets_root
from corrkit.evaluation import geodesic_errors
from corrkit.geodesics import HeatGeodesics
from corrkit.pipeline import run_match
from corrkit.shape import Shape

SHAPE = "tr_reg_000"  # a training shape: parameters are never tuned on shapes 80-99

pytestmark = pytest.mark.dataset


def _faust():
    path = datasets_root() / "faust_r" / f"{SHAPE}.off"
    if not path.exists():
        pytest.skip(f"dataset not found at {path} (set CORRKIT_DATASETS)")
    return path


def remeshed_copy(path, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh at ``path`` remeshed to about ``n`` vertices."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    if ms.current_mesh().vertex_number() < n:
        ms.meshing_surface_subdivision_loop(iterations=1, threshold=pymeshlab.PercentageValue(0))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=2 * n, preservenormal=True, preservetopology=True,
                                                optimalplacement=True)
    m = ms.current_mesh()
    return np.array(m.vertex_matrix(), float), np.array(m.face_matrix(), np.int64)


@pytest.fixture(scope="module")
def source():
    return Shape.load(_faust())


@pytest.mark.parametrize("n", [1000, 18000])
def test_matching_a_remeshed_copy_of_itself(source, n, monkeypatch, tmp_path):
    from scipy.spatial import cKDTree

    import corrkit.threads

    monkeypatch.setattr(corrkit.threads, "available_cores", lambda: 1)  # shared cores: one thread is faster
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    V, F = remeshed_copy(source.path, n)
    target = Shape(V, F, f"copy{n}")
    assert abs(target.n_vertices - n) < 0.05 * n
    gt = cKDTree(source.vertices).query(target.vertices)[1]  # target vertex -> nearest source vertex
    res = run_match(source, target, None, "fmap", {}, "ifm", {"samples": 500}, threads=1)
    lines = np.random.default_rng(0).choice(target.n_vertices, 300, replace=False)
    dist = HeatGeodesics(source.vertices, source.faces, W=source.laplacian[0], A=source.laplacian[1])
    err = geodesic_errors(res.p2p, gt[lines], lines, source, distances=dist)
    # error of the ground truth itself: half an edge; a left-right flip would give ~0.5
    assert np.mean(err) < 0.03, np.mean(err)
    assert np.median(err) < 0.02
