"""The confidence's face-based signals on point clouds (conf14): one-ring triangles, fold-over, stretch,
winding, and the distortion signal across a cloud's separate pieces. Each is checked against the mesh
the cloud's points come from, against the identity and a mirror map, or against its definition."""

import warnings

import numpy as np
import pytest
from meshes import icosphere
from test_hypotheses import rotated_body_pair

from corrkit.confidence import distortion_signal, fold_signal, model_inputs, stretch_signal
from corrkit.confidence_signals import DISTORTION_OFFSET, _relative_deviation, orientation_sign
from corrkit.geometry import edges, vertex_normals
from corrkit.local_triangles import cloud_triangles, shape_edges, shape_normals, shape_triangles
from corrkit.shape import Shape


def _cloud(shape: Shape, normals: np.ndarray | None = None) -> Shape:
    """The shape's vertices as a point cloud (estimated normals unless given)."""
    return Shape(shape.vertices.copy(), None, shape.name + "_cloud", normals=normals)


@pytest.fixture(scope="module")
def body():
    """:func:`rotated_body_pair` and the target's vertex cloud: ``(M, N, N_cloud, perm, mirror)``."""
    M, N, perm, mirror = rotated_body_pair()
    return M, N, _cloud(N), perm, mirror


def test_cloud_triangles_are_one_rings_wound_by_the_normals():
    V, F = icosphere(3)
    T = cloud_triangles(V, V)  # the unit sphere's normals are its positions
    assert T.shape[1] == 3 and len(T) >= 2.5 * len(F)  # each triangle in up to three fans
    assert np.array_equal(np.unique(T[:, 0]), np.arange(len(V)))  # every point has a fan
    normal = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert (np.einsum("ij,ij->i", normal, V[T[:, 0]]) > 0).all()  # outward, as the normals
    # on a sphere the tangent Delaunay one rings are the icosphere's own triangles
    mesh = {tuple(sorted(f)) for f in F.tolist()}
    assert np.mean([tuple(sorted(t)) in mesh for t in T.tolist()]) > 0.95
    inward = cloud_triangles(V, -V)  # wound the other way (cocircular points may take the other diagonal)
    normal = np.cross(V[inward[:, 1]] - V[inward[:, 0]], V[inward[:, 2]] - V[inward[:, 0]])
    assert (np.einsum("ij,ij->i", normal, V[inward[:, 0]]) < 0).all()


def test_a_mesh_keeps_its_faces_normals_and_winding_bit_for_bit(body):
    M, N, _, perm, _ = body
    assert shape_triangles(N) is N.faces
    np.testing.assert_array_equal(shape_edges(N), edges(N.faces))
    np.testing.assert_array_equal(shape_normals(M), vertex_normals(M.vertices, M.faces))
    # the fold-over of the round-13 formula, written out here
    img = perm[N.faces]
    Y = M.vertices[img]
    normal = np.cross(Y[:, 1] - Y[:, 0], Y[:, 2] - Y[:, 0])
    area = np.linalg.norm(normal, axis=1)
    flipped = np.einsum("ij,ij->i", normal, vertex_normals(M.vertices, M.faces)[img].sum(1)) < 0
    bad = np.bincount(N.faces.ravel(), np.repeat(area * flipped, 3), minlength=N.n_vertices)
    total = np.bincount(N.faces.ravel(), np.repeat(area, 3), minlength=N.n_vertices)
    np.testing.assert_array_equal(fold_signal(M, N, perm), bad / np.maximum(total, 1e-300))


def test_the_cloud_fold_sees_no_fold_in_the_identity_and_a_fold_in_the_mirror(body):
    M, N, cloud, perm, mirror = body
    M_cloud = _cloud(M)
    for source, target in ((M, cloud), (M_cloud, cloud), (M_cloud, N)):
        assert fold_signal(source, target, perm).mean() < 0.02
        assert model_inputs(target, {"fold": fold_signal(source, target, perm)})["fold"].max() == 0.0
        flipped = fold_signal(source, target, mirror[perm])
        assert flipped.mean() > 0.9  # nearly every image triangle is flipped
    # close to the mesh's signal on the same vertices: the shares beyond the model's threshold agree
    mesh_fold = model_inputs(N, {"fold": fold_signal(M, N, mirror[perm])})["fold"] > 0
    cloud_fold = model_inputs(cloud, {"fold": fold_signal(M, cloud, mirror[perm])})["fold"] > 0
    assert mesh_fold.mean() > 0.95 and np.mean(mesh_fold == cloud_fold) > 0.95
    # so the model's fold term of the mirrored map is as large on the cloud as on the mesh
    terms = [model_inputs(t, {"fold": fold_signal(M, t, mirror[perm])})["fold"].mean() for t in (N, cloud)]
    assert terms[0] > 0.3 and abs(terms[1] - terms[0]) < 0.05


def test_the_cloud_stretch_is_zero_for_the_identity_and_close_to_the_mesh_stretch(body):
    M, N, cloud, perm, _ = body
    same = Shape(M.vertices.copy(), None, "same")  # the source's own points: no rescaling either
    np.testing.assert_array_equal(stretch_signal(same, same, np.arange(M.n_vertices)), 0.0)
    # the body stretched by 1.6 along its length: on the cloud's one-ring edges about as on the mesh's
    stretched = Shape(M.vertices * [1.6, 1.0, 1.0], M.faces, "stretched")
    s_mesh, s_cloud = stretch_signal(stretched, N, perm), stretch_signal(stretched, cloud, perm)
    assert s_mesh.mean() > 0.15 and np.abs(s_mesh - s_cloud).mean() < 0.05
    # a tear (a fifth of the matches sent to random vertices) stands out on both
    rng = np.random.default_rng(0)
    torn, wrong = perm.copy(), rng.choice(N.n_vertices, N.n_vertices // 5, replace=False)
    torn[wrong] = rng.integers(0, M.n_vertices, len(wrong))
    for target in (N, cloud):
        assert stretch_signal(M, target, torn)[wrong].mean() > 2.0 > stretch_signal(M, target, perm).max()


def test_the_winding_of_a_cloud_follows_its_normals(body):
    _, N, cloud, _, _ = body
    assert orientation_sign(cloud) == 1.0
    assert orientation_sign(_cloud(N, normals=-cloud.normals)) == -1.0
    assert orientation_sign(Shape(N.vertices, N.faces[:, ::-1])) == -1.0


def test_the_relative_deviation_across_pieces_is_defined_without_warnings():
    dN = np.array([[0.0, 1.0, np.inf, np.inf], [2.0, 0.5, 1.0, np.inf]])
    dM = np.array([[0.5, 1.0, 3.0, np.inf], [2.0, np.inf, np.inf, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rel = _relative_deviation(dN, dM, DISTORTION_OFFSET)
    o = DISTORTION_OFFSET
    np.testing.assert_array_equal(rel, [[0.5 / o, 0.0, 1 / o, 0.0], [0.0, 1 / o, 1 / o, 1 / o]])
    finite = np.array([[1.0, 2.0]]), np.array([[1.5, 1.0]])
    np.testing.assert_array_equal(_relative_deviation(*finite, o), np.abs(finite[0] - finite[1]) / (o + finite[0]))


def test_the_distortion_signal_of_a_cloud_with_a_stray_point_warns_nothing(body):
    M, N, _, perm, _ = body
    far = N.vertices.copy()
    far[0] += 10.0 * (far.max(0) - far.min(0))  # one point far away: a piece of its own
    cloud = Shape(far, None, "stray")
    anchors = np.array([0, 5, 50, 100, 200, 300])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        d = distortion_signal(M, cloud, perm, anchors)
    assert np.isfinite(d).all() and d[0] == pytest.approx(1.0 / DISTORTION_OFFSET)
