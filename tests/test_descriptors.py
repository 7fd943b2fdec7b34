"""WKS/HKS against invariants that follow from A-orthonormality; the descriptor plugins and file features."""

import sys
import types

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy

from corrkit.descriptors import hks, landmark_hks, landmark_wks, normalize_columns, wks
from corrkit.shape import Shape


def _basis():
    V, F = bumpy_torus(30, 15)
    s = Shape(V, F)
    return s, *s.eigenbasis(40, use_cache=False)


def test_each_wks_and_hks_column_integrates_to_one():
    # sum_x a_x phi_i(x)^2 = 1 and the filter weights sum to one, so every column integrates to 1
    s, evals, evecs = _basis()
    for desc in (wks(evals, evecs, 30), hks(evals, evecs, 30)):
        np.testing.assert_allclose(s.mass @ desc, 1.0, rtol=1e-10)


def test_landmark_kernels_integrate_to_zero():
    # sum_x a_x phi_i(x) = 0 for i > 1 and the constant eigenfunction is skipped by WKS
    s, evals, evecs = _basis()
    np.testing.assert_allclose(s.mass @ landmark_wks(evals, evecs, [3, 50], 8), 0.0, atol=1e-10)


def test_landmark_kernel_is_symmetric_in_its_two_points():
    s, evals, evecs = _basis()
    a, b = 7, 222
    ka = landmark_hks(evals, evecs, [a], 5)
    kb = landmark_hks(evals, evecs, [b], 5)
    np.testing.assert_allclose(ka[b], kb[a], rtol=1e-10)


def test_descriptors_follow_a_vertex_permutation():
    V, F = bumpy_torus(30, 15)
    V2, F2, perm = permuted_copy(V, F)
    e1, p1 = Shape(V, F).eigenbasis(30, use_cache=False)
    e2, p2 = Shape(V2, F2).eigenbasis(30, use_cache=False)
    np.testing.assert_allclose(wks(e1, p1, 20)[perm], wks(e2, p2, 20), atol=1e-8)


def test_normalize_columns_gives_unit_area_norm():
    s, evals, evecs = _basis()
    d = normalize_columns(wks(evals, evecs, 10), s.mass)
    np.testing.assert_allclose(np.sqrt(s.mass @ d**2), 1.0)


# ---------------------------------------------------------------------------------------------
# Descriptor plugins, and descriptors read from a file
# ---------------------------------------------------------------------------------------------


def _file_mesh(tmp_path, name="shape"):
    """A torus written with an unreferenced vertex first and one duplicated vertex, so the file's
    vertex order differs from the cleaned one."""
    from meshes import write_off

    V, F = bumpy_torus(24, 12)
    stray = np.array([[5.0, 5.0, 5.0]])
    Vf = np.concatenate([stray, V, V[[7]]])  # file vertex 0 is unreferenced, the last duplicates vertex 7
    Ff = F + 1
    Ff[0, Ff[0] == 8] = len(Vf) - 1  # the first face uses the duplicate instead of vertex 7
    path = tmp_path / f"{name}.off"
    write_off(path, Vf, Ff)
    s = Shape.load(path)
    assert s.n_file_vertices == len(Vf) and s.n_vertices == len(V)
    return s


def test_file_descriptor_reads_rows_in_the_mesh_files_vertex_order(tmp_path):
    from corrkit.descriptors import file_descriptor

    s = _file_mesh(tmp_path)
    np.save(tmp_path / "shape.npy", np.arange(s.n_file_vertices, dtype=float)[:, None] * [1.0, -2.0])
    got = file_descriptor(s)
    np.testing.assert_array_equal(got[:, 0], s.clean_to_file)  # row of cleaned vertex i = its file vertex
    np.testing.assert_array_equal(got[:, 1], -2.0 * s.clean_to_file)
    # Landmarks add WKS kernels centred at them.
    with_lm = file_descriptor(s, np.array([3, 40]), landmark_energies=4, descriptor_k=20)
    evals, evecs = s.eigenbasis(20)
    np.testing.assert_array_equal(with_lm[:, 2:], landmark_wks(evals, evecs, [3, 40], 4))


def test_wks_saved_in_file_order_gives_the_same_initial_map_as_wks(tmp_path):
    """The file path must reproduce the built-in descriptor exactly when it holds the same features."""
    from corrkit.descriptors import wks_descriptor
    from corrkit.initial import descriptor_fmap

    M = _file_mesh(tmp_path, "source")
    N = Shape(*permuted_copy(*bumpy_torus(24, 12), seed=3)[:2], name="target")
    for s in (M, N):
        clean = wks_descriptor(s, None, 40, 30, 3)
        np.save(tmp_path / f"{s.name}.npy", clean[s.file_to_clean])
    lm = np.array([[5, 9], [100, 20]])
    # search off: the plain fit, so the descriptors are the only difference (the search's own
    # determinism is tested in test_hypotheses.py)
    common = {"k": 12, "descriptor_k": 40, "n_descriptors": 30, "subsample": 3, "landmark_energies": 4,
              "search": "off"}
    a = descriptor_fmap(M, N, lm, descriptor="wks", **common)
    b = descriptor_fmap(M, N, lm, descriptor="file", descriptor_file=str(tmp_path / "{stem}.npy"), **common)
    np.testing.assert_array_equal(a.C, b.C)


@pytest.mark.parametrize("content, message", [
    (None, "descriptor file not found"),
    ("rows", "has 9 rows but the mesh file has"),
    ("nan", "NaN or infinite values .* vertex 4, feature 1"),
    ("ndim", r"has shape \(.*, 2, 2\), not \(vertices, features\)"),
    ("npz", "several arrays"),
    ("text", "cannot read a .npy array"),
    ("complex", "not real numbers"),
    ("empty", "no feature columns"),
])
def test_file_descriptor_errors_say_what_is_wrong(tmp_path, content, message):
    from corrkit.descriptors import file_descriptor
    from corrkit.errors import DescriptorError

    s = _file_mesh(tmp_path)
    n = s.n_file_vertices
    path = tmp_path / "shape.npy"
    if content == "rows":
        np.save(path, np.zeros((9, 3)))
    elif content == "nan":
        bad = np.zeros((n, 3))
        bad[4, 1] = np.nan
        np.save(path, bad)
    elif content == "ndim":
        np.save(path, np.zeros((n, 2, 2)))
    elif content == "npz":
        np.savez(tmp_path / "shape.npz", a=np.zeros(n))
        path = tmp_path / "shape.npz"
    elif content == "text":
        path.write_text("not an array")
    elif content == "complex":
        np.save(path, np.zeros((n, 2), complex))
    elif content == "empty":
        np.save(path, np.zeros((n, 0)))
    with pytest.raises(DescriptorError, match=message) as info:
        file_descriptor(s, descriptor_file=path.name)
    assert str(path) in str(info.value)


def test_descriptor_file_template_is_resolved_beside_the_mesh(tmp_path):
    from corrkit.descriptors import descriptor_path
    from corrkit.errors import DescriptorError

    s = _file_mesh(tmp_path)
    assert descriptor_path(s, "{stem}.npy") == tmp_path / "shape.npy"
    assert descriptor_path(s, "features/{stem}_dn.npy") == tmp_path / "features" / "shape_dn.npy"
    assert descriptor_path(s, str(tmp_path / "x" / "{stem}.npy")) == tmp_path / "x" / "shape.npy"
    with pytest.raises(DescriptorError, match="template"):
        descriptor_path(s, "{name}.npy")


def test_initialiser_runs_any_registered_descriptor_plugin(monkeypatch):
    """No hard-coded descriptor list: the initialiser looks the name up in the registry."""
    from corrkit.initial import descriptor_fmap
    from corrkit.registry import Param, PluginSpec, Registry

    calls = []

    def coords(shape, landmarks=None, subsample=1):
        calls.append(subsample)
        return np.hstack([shape.vertices, shape.vertices ** 2])

    import corrkit.registry as reg_module

    spec = PluginSpec("descriptor", "coords", "test", "tests_coords:coords",
                      (Param("subsample", "int", 1, "kept for the test"),))
    monkeypatch.setitem(sys.modules, "tests_coords", types.SimpleNamespace(coords=coords))
    reg = Registry([*reg_module.registry(), spec])
    monkeypatch.setattr(reg_module, "_REGISTRY", reg)
    s = Shape(*bumpy_torus(20, 10))
    init = descriptor_fmap(s, s, None, k=8, descriptor="coords", subsample=4)
    assert calls == [4, 4]  # the initialiser's own subsample reached the plugin, once per shape
    np.testing.assert_allclose(np.abs(init.C), np.eye(8), atol=1e-6)  # a shape against itself
