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


def _cloud_note(source_area: float, target_area: float, ratio: float | None) -> tuple[object, str]:
    import warnings
    from types import SimpleNamespace

    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = detect_partiality(SimpleNamespace(area=source_area, is_point_cloud=True),
                                  SimpleNamespace(area=target_area, is_point_cloud=False), "auto", ratio)
    notes = [str(c.message) for c in caught if issubclass(c.category, ShapeWarning)]
    assert len(notes) == 1, notes
    return found, notes[0]


def test_a_given_ratio_with_a_point_cloud_is_named_in_the_note_not_the_measured_one():
    """partial=auto, partial_ratio=0.7, areas 95 % apart: the note said "95.0 % of the other's area (under
    90 %)", false, and never mentioned the ratio the user typed. Which shape is the part is still unknown
    (the ratio exists for shapes in other units, so the areas cannot say), so the pair stays complete."""
    found, note = _cloud_note(0.95, 1.0, 0.7)
    assert found is None
    assert "partial_ratio 0.7" in note and "not used" in note
    assert "95.0 %" not in note and "under 90 %" not in note
    assert "partial=source" in note and "partial=target" in note


def test_a_given_ratio_with_a_smaller_point_cloud_quotes_the_given_ratio():
    found, note = _cloud_note(0.6, 1.0, 0.8)
    assert found is None and "partial_ratio 0.8" in note and "60.0 %" not in note


def test_without_a_ratio_the_point_cloud_note_is_unchanged():
    found, note = _cloud_note(0.6, 1.0, None)
    assert found is None and "one shape has 60.0 % of the other's area" in note and "partial=source" in note


def test_grown_anchors_never_take_a_point_with_no_path_as_the_farthest():
    """A cloud point far from the rest has no path (its own piece of the matching Laplacian): its
    distance to the anchors is inf, which ``argmax`` took as the farthest. The cycle check kept it out on
    FAUST_r (review16); with the check open (``cycle`` huge) every point is a candidate."""
    from corrkit.geodesics import geodesic_solver
    from corrkit.partial_init import grown_anchors
    from corrkit.shape import Shape

    V, F = icosphere(3)
    points = V.copy()
    points[7] += [10.0, 0.0, 0.0]
    part, full = Shape(points, None, "cloud with a stray point"), Shape(V, F, "sphere")
    assert np.isinf(geodesic_solver(part, for_matching=True).distances([0]).ravel()[7])
    landmarks = np.array([0, 300])
    _, _, on_part, on_full = grown_anchors(part, full, landmarks, landmarks, rounds=4, cycle=1e9)
    assert len(on_part) == 6 and 7 not in on_part.tolist()


def test_a_map_is_bit_identical_with_its_eigenbases_from_the_disk_cache(tmp_path, monkeypatch):
    """The first run solved the eigenbases (columns contiguous, as ARPACK gives them), the second read them
    from the disk cache (rows contiguous): equal values in another memory layout, and BLAS products of two
    layouts differ in the last bits, so C did (by up to 1.8e-15 here; the point map was equal; wire16)."""
    from meshes import bumpy_torus

    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    V, F = bumpy_torus(24, 12)
    runs = []
    for _ in range(2):
        S, T = Shape(V, F, "S"), Shape(V[::-1].copy(), F.max() - F[:, ::-1], "T")
        runs.append(run_match(S, T, None, "fmap", None, "zoomout", {"k_max": 30}))
    assert len(list(tmp_path.rglob("*.npz"))) == 2  # the second run's bases came from the cache
    assert np.array_equal(runs[0].p2p, runs[1].p2p)
    assert np.array_equal(runs[0].init.C, runs[1].init.C) and np.array_equal(runs[0].final.C, runs[1].final.C)
