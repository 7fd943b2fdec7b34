"""Round-17 leftovers of review16: a dataset folder's point clouds, ``partial_ratio`` with a point cloud,
and ``grown_anchors`` with a part point that has no path."""

from __future__ import annotations

import numpy as np
from meshes import fibonacci_sphere, icosphere, write_off


def test_a_dataset_folder_lists_and_loads_its_point_clouds(tmp_path):
    from corrkit.datasets import CorrespondenceDataset

    V, F = icosphere(2)
    write_off(tmp_path / "mesh_01.off", V, F)
    points = fibonacci_sphere(200)
    np.savetxt(tmp_path / "cloud_02.xyz", points)
    (tmp_path / "corres").mkdir()
    np.savetxt(tmp_path / "corres" / "mesh_01.vts", [1, 2, 3], fmt="%d")
    np.savetxt(tmp_path / "corres" / "cloud_02.vts", [5, 6, 7], fmt="%d")
    dataset = CorrespondenceDataset(tmp_path)
    assert dataset.names() == ["cloud_02", "mesh_01"]
    assert dataset.resolve_name("cloud_02.xyz") == dataset.resolve_name(2) == "cloud_02"
    cloud = dataset.load("cloud_02")
    assert cloud.n_vertices == 200 and np.allclose(cloud.vertices, points)
    assert dataset.vts("cloud_02").tolist() == [4, 5, 6]


def test_a_folder_of_point_clouds_alone_is_a_dataset(tmp_path):
    from corrkit.datasets import CorrespondenceDataset

    np.savetxt(tmp_path / "a.xyz", fibonacci_sphere(50))
    assert CorrespondenceDataset(tmp_path).names(with_ground_truth=False) == ["a"]
