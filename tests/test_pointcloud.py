"""Point clouds: readers, the robust Laplacian against closed forms, geodesics, matching mesh vs cloud."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from meshes import fibonacci_sphere, grid, icosphere

from corrkit.errors import ShapeError
from corrkit.shape import Shape

# -- readers ------------------------------------------------------------------------------------


def test_xyz_pts_ply_obj_and_pcd_point_clouds_load_with_their_normals(tmp_path):
    P = fibonacci_sphere(400)
    def rows(A):
        return "\n".join(" ".join(repr(float(x)) for x in r) for r in A)

    (tmp_path / "a.xyz").write_text("# x y z nx ny nz\n" + rows(np.hstack([P, P])))
    (tmp_path / "b.pts").write_text(f"{len(P)}\n" + "\n".join(f"{x} {y} {z} 7 10 20 30" for x, y, z in P))
    ply = ["ply", "format ascii 1.0", f"element vertex {len(P)}", "property float x", "property float y",
           "property float z", "property float nx", "property float ny", "property float nz", "end_header"]
    (tmp_path / "c.ply").write_text("\n".join(ply) + "\n" + rows(np.hstack([P, -P])) + "\n")
    (tmp_path / "d.obj").write_text("\n".join(f"v {x} {y} {z}" for x, y, z in P) + "\n")
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    pcd.normals = o3d.utility.Vector3dVector(P)
    o3d.io.write_point_cloud(str(tmp_path / "e.pcd"), pcd)
    for name, normals in (("a.xyz", P), ("b.pts", None), ("c.ply", -P), ("d.obj", None), ("e.pcd", P)):
        s = Shape.load(tmp_path / name)
        assert s.is_point_cloud and s.n_vertices == len(P), name
        np.testing.assert_allclose(s.vertices, P, atol=1e-6, err_msg=name)
        if normals is not None:
            np.testing.assert_allclose(s.normals, normals, atol=1e-5, err_msg=name)
        else:  # estimated, oriented consistently: all outward or all inward on a sphere
            dots = (s.normals * P).sum(axis=1)
            assert (np.abs(dots) > 0.9).all() and ((dots > 0).all() or (dots < 0).all()), name
        assert s.laplacian_kind == "robust"


def test_bad_point_cloud_files_get_clear_errors(tmp_path):
    bad = {"count.pts": "5\n0 0 0\n1 0 0\n", "words.xyz": "0 0 0\n1 zero 0\n", "short.xyz": "0 0\n",
           "empty.xyz": "# nothing\n", "nan.xyz": "\n".join(["0 0 0"] * 60 + ["nan 0 0"]),
           "few.xyz": "\n".join(f"{i} 0 0" for i in range(10))}
    expected = {"count.pts": "declares 5 points but 2 follow", "words.xyz": "line 2 is not a row of numbers",
                "short.xyz": "a point needs x y z", "empty.xyz": "holds no points",
                "nan.xyz": "NaN or infinite", "few.xyz": "only 10 distinct points"}
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ShapeError, match=expected[name]):
            Shape.load(tmp_path / name)


def test_repeated_points_are_merged_and_indices_refer_to_the_file(tmp_path):
    P = fibonacci_sphere(300)
    rows = np.vstack([P, P[:7]])  # 7 repeats at the end
    (tmp_path / "r.xyz").write_text("\n".join(" ".join(repr(float(x)) for x in r) for r in rows))
    s = Shape.load(tmp_path / "r.xyz")
    assert s.n_vertices == 300 and s.n_file_vertices == 307
    np.testing.assert_array_equal(s.file_to_clean[300:], np.arange(7))
    np.testing.assert_allclose(s.vertices[s.file_to_clean], rows)


# -- the robust Laplacian against closed forms ---------------------------------------------------


SPHERE = np.array([l * (l + 1) for l in range(5) for _ in range(2 * l + 1)], dtype=float)  # unit sphere


def _unit_area_to_sphere(evals: np.ndarray) -> np.ndarray:
    """Eigenvalues of a unit-area shape (Shape.eigenbasis) back to the unit sphere's (area 4 pi)."""
    return evals / (4 * np.pi)


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_robust_laplacian_spectrum_matches_the_unit_sphere(kind):
    if kind == "mesh":
        V, F = icosphere(4)
        s = Shape(V, F, laplacian="robust")
        tol = 0.01
    else:
        s = Shape(fibonacci_sphere(4000), None)
        tol = 0.03
    evals = _unit_area_to_sphere(s.eigenbasis(25, use_cache=False)[0])
    assert abs(evals[0]) < 1e-6
    np.testing.assert_allclose(evals[1:], SPHERE[1:], rtol=tol)
    assert abs(s.area - 4 * np.pi) / (4 * np.pi) < 0.01


def _square_neumann(count: int) -> np.ndarray:
    """The first ``count`` Neumann eigenvalues of the unit square: pi^2 (a^2 + b^2)."""
    vals = sorted(np.pi**2 * (a * a + b * b) for a in range(8) for b in range(8))
    return np.array(vals[:count])


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_robust_laplacian_spectrum_matches_the_unit_square(kind):
    V, F = grid(61, 61, jitter=0.2 if kind == "mesh" else 0.0)
    if kind == "mesh":
        s = Shape(V, F, laplacian="robust")
        tol = 0.01
    else:
        rng = np.random.default_rng(0)
        P = V + np.concatenate([rng.uniform(-0.2, 0.2, (len(V), 2)) / 60, np.zeros((len(V), 1))], axis=1)
        s = Shape(np.clip(P, 0, 1), None)
        tol = 0.05
    evals = s.eigenbasis(12, use_cache=False)[0]  # unit-area shape: the unit square itself
    np.testing.assert_allclose(evals[1:], _square_neumann(12)[1:], rtol=tol)


def test_point_cloud_geodesics_follow_great_circles():
    """Evaluation geodesics on a point cloud: the heat method on its robust Laplacian."""
    from corrkit.geodesics import geodesic_solver

    P = fibonacci_sphere(5000)
    s = Shape(P, None)
    d = geodesic_solver(s).distances([0, 1234])
    exact = np.arccos(np.clip(P[[0, 1234]] @ P.T, -1, 1))
    far = exact > 0.3
    rel = np.abs(d[far] - exact[far]) / exact[far]
    assert rel.mean() < 0.05


# -- matching ------------------------------------------------------------------------------------


def _strip():
    from corrkit.mapio import read_p2p
    from corrkit.samples import sample_pair

    paths = sample_pair()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        S, T = Shape.load(paths["source"]), Shape.load(paths["target"])
    gt = read_p2p(paths["gt"])
    from corrkit.landmarks import read_landmarks

    return S, T, gt, read_landmarks(paths["landmarks"])


def _error(p2p, gt, S):
    from corrkit.geodesics import geodesic_solver

    D = geodesic_solver(S).distances(np.arange(S.n_vertices))
    return float(D[gt, p2p].mean() / np.sqrt(S.area))


@pytest.mark.slow
def test_a_point_cloud_and_its_mesh_give_maps_within_tolerance():
    """The strip sample as meshes, as vertex clouds, and mixed: IFM errors within 0.01 sqrt(area)
    of the mesh pair's (the mesh pair's own error is about 0.007), and the maps agree on most vertices."""
    from corrkit.pipeline import run_match

    S, T, gt, lm = _strip()
    clouds = {"S": Shape(S.vertices, None, "S_cloud"), "T": Shape(T.vertices, None, "T_cloud")}
    mesh = run_match(S, T, lm, "fmap", None, "ifm", None).p2p
    err_mesh = _error(mesh, gt, S)
    for name, (a, b) in {"clouds": (clouds["S"], clouds["T"]), "mesh->cloud": (S, clouds["T"]),
                         "cloud->mesh": (clouds["S"], T)}.items():
        p2p = run_match(a, b, lm, "fmap", None, "ifm", None).p2p
        err = _error(p2p, gt, S)
        assert err < err_mesh + 0.01, (name, err, err_mesh)
        gap = _error(p2p, mesh, S)  # distance between the two maps' images
        assert gap < 0.02, (name, gap)


def test_tangent_frames_are_orthonormal_and_right_handed():
    from corrkit.geometry import tangent_frames

    rng = np.random.default_rng(0)
    N = rng.normal(size=(200, 3)) * rng.uniform(0.1, 10, size=(200, 1))  # any length
    N[0], N[1] = [1.0, 0, 0], [0, 0, -3.0]  # both helper branches
    t1, t2 = tangent_frames(N)
    unit = N / np.linalg.norm(N, axis=1, keepdims=True)
    for a, b in ((t1, t1), (t2, t2)):
        np.testing.assert_allclose(np.einsum("ij,ij->i", a, b), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t1, t2), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", t1, unit), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(t1, t2), unit, atol=1e-12)


def test_tangent_gradient_of_a_linear_function_on_a_plane_is_exact():
    """On a plane the gradient of f(x) = a . x is a's projection onto the plane, at every point."""
    from corrkit.pointcloud import tangent_gradient

    rng = np.random.default_rng(1)
    uv = rng.uniform(-1, 1, size=(400, 2))
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    e1 = np.array([2.0, -1.0, 0.0]) / np.sqrt(5.0)
    e2 = np.cross(normal, e1)
    P = uv[:, :1] * e1 + uv[:, 1:] * e2 + [0.3, -0.2, 5.0]
    a = np.array([0.7, -1.3, 2.1])
    G = tangent_gradient(P, np.tile(normal, (len(P), 1)))
    g = (G @ (P @ a)).reshape(-1, 3)
    np.testing.assert_allclose(g, np.tile(a - (a @ normal) * normal, (len(P), 1)), atol=1e-9)


def test_estimated_normals_of_a_sphere_are_radial_and_outward():
    from corrkit.pointcloud import estimate_normals

    rng = np.random.default_rng(2)
    X = rng.normal(size=(2000, 3))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    n = estimate_normals(2.0 * X + [1.0, 0, 0])
    assert np.min(np.einsum("ij,ij->i", n, X)) > 0.95  # radial, and every one outward


# -- shortcut-free neighbourhoods ----------------------------------------------------------------


def _two_sheets(gap: float = 0.16) -> tuple[np.ndarray, np.ndarray]:
    """Two parallel jittered 21 x 21 grids (spacing 0.05, unit squares) ``gap`` apart, and their
    (+z) normals. The jitter keeps the local Delaunay triangulations unique."""
    u = np.linspace(0.0, 1.0, 21)
    X, Y = np.meshgrid(u, u)
    sheet = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    sheet[:, :2] = np.clip(sheet[:, :2] + np.random.default_rng(0).uniform(-0.01, 0.01, (len(sheet), 2)), 0, 1)
    P = np.vstack([sheet, sheet + [0.0, 0.0, gap]])
    return P, np.tile([0.0, 0.0, 1.0], (len(P), 1))


def test_the_surface_laplacian_has_no_shortcut_between_two_nearby_sheets():
    """Two sheets closer than the neighbourhoods' radius: the package's Laplacian couples them, the
    surface construction keeps them apart (two zero eigenvalues, no stiffness between them)."""
    import scipy.sparse.linalg as sla

    from corrkit.pointcloud import point_cloud_laplacian, surface_neighbours, surface_point_cloud_laplacian

    P, N = _two_sheets()
    half = len(P) // 2
    W0, _ = point_cloud_laplacian(P)
    assert abs(W0[:half, half:]).sum() > 0  # the shortcut the construction removes
    _, idx, keep = surface_neighbours(P, N, 30)
    assert not ((idx[:half] >= half) & keep[:half]).any() and not ((idx[half:] < half) & keep[half:]).any()
    assert keep[:half][idx[:half] < half].mean() > 0.95  # within a sheet nearly all stay
    W, A = surface_point_cloud_laplacian(P, N)
    assert abs(W[:half, half:]).sum() == 0
    evals = np.sort(sla.eigsh(W, 3, A, sigma=-1e-3)[0])
    assert abs(evals[0]) < 1e-8 and abs(evals[1]) < 1e-8 and evals[2] > 1.0
    assert abs(A.diagonal()[:half].sum() - 1.0) < 0.03  # each sheet keeps its own area


def test_touching_spheres_get_outward_normals_and_a_weak_coupling():
    """Two unit spheres half a point spacing apart: a spanning tree alone orients one of them
    inward; the outside vote turns both outward. The surface Laplacian couples the spheres where
    they touch less than the package's: in stiffness 23 against 61 at the default tilt of 45
    degrees, 5.0 at 30 degrees (measured)."""
    from corrkit import pointcloud as pc

    A = fibonacci_sphere(1500)
    B = A + [2.0 + 0.5 * pc.mean_spacing(A), 0.0, 0.0]
    P = np.vstack([A, B])
    outward = np.vstack([A, A])
    _, idx = pc.knn(P, 12)
    tree_only = pc.orient_normals(P, pc.estimate_normals(P), idx)
    assert min(np.mean((tree_only * outward).sum(1) > 0), np.mean((tree_only * outward).sum(1) < 0)) > 0.4
    N = pc.estimate_normals(P)
    assert np.mean((N * outward).sum(axis=1) > 0) > 0.995  # all but a few points at the contact itself
    half = len(A)
    W0, _ = pc.point_cloud_laplacian(P)
    W, _ = pc.surface_point_cloud_laplacian(P, N)
    assert abs(W[:half, half:]).sum() < 0.5 * abs(W0[:half, half:]).sum()
    W30, _ = pc.surface_point_cloud_laplacian(P, N, max_tilt=30.0)
    assert abs(W30[:half, half:]).sum() < 0.1 * abs(W0[:half, half:]).sum()


def test_open_surfaces_keep_the_spanning_tree_orientation():
    """On an open sheet there is no outside to vote: the normals stay consistent (one sign)."""
    from corrkit.pointcloud import estimate_normals

    P, _ = _two_sheets()
    sheet = P[: len(P) // 2] + np.array([0, 0, 1.0]) * 0.1 * np.sin(3 * P[: len(P) // 2, :1])
    dots = estimate_normals(sheet)[:, 2]
    assert (dots > 0.5).all() or (dots < -0.5).all()
