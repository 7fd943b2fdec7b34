"""Qt-light pieces of the app: camera maths, rendering agrees with picking, inverse maps, model, autosave."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import torus
from corrkit_app.camera import OrbitCamera
from corrkit_app.picking import Picker, inverse_map

from corrkit.errors import LandmarkError


def _camera(V):
    cam = OrbitCamera(width=800, height=600)
    cam.fit(V)
    return cam


def test_ray_and_projection_are_inverse():
    V, _ = torus()
    cam = _camera(V)
    cam.orbit(73, -41)
    cam.pan(12, -30)
    cam.zoom(1.5)
    rng = np.random.default_rng(0)
    for px, py in rng.uniform([0, 0], [800, 600], size=(20, 2)):
        o, d = cam.ray(px, py)
        got, z = cam.project(o + 3.7 * d)
        np.testing.assert_allclose(got[0], [px, py], atol=1e-9)
        assert z[0] > 0
    # The extrinsic matrix agrees with project().
    E, K = cam.extrinsic(), cam.intrinsic_matrix()
    cam_pts = (E[:3, :3] @ V[:5].T).T + E[:3, 3]
    pix = (K @ cam_pts.T).T
    np.testing.assert_allclose(pix[:, :2] / pix[:, 2:], cam.project(V[:5])[0], atol=1e-9)


def test_orbit_and_pan_follow_the_mouse():
    V, _ = torus()
    cam = _camera(V)
    front = cam.center - 0.5 * cam.radius * cam.R[2]  # a point between centre and camera
    x0 = cam.project(front[None])[0][0]
    cam.orbit(30, 0)
    assert cam.project(front[None])[0][0][0] > x0[0]  # dragging right turns the front to the right
    cam.reset()
    cam.orbit(0, 30)
    assert cam.project(front[None])[0][0][1] > x0[1]  # dragging down turns it down
    cam.reset()
    c0 = cam.project(cam.center[None])[0][0]
    cam.pan(25, -10)
    np.testing.assert_allclose(cam.project(cam.home_center[None])[0][0], c0 + [25, -10], atol=1e-6)
    assert np.allclose(cam.R @ cam.R.T, np.eye(3)) and np.linalg.det(cam.R) == pytest.approx(1.0)


def test_relative_state_links_shapes_of_different_size():
    V, _ = torus()
    a, b = _camera(V), _camera(3 * V + [5, 0, 1])
    a.orbit(40, 25)
    a.zoom(2)
    a.pan(10, 5)
    b.set_relative_state(a.relative_state())
    np.testing.assert_allclose(b.R, a.R, atol=1e-12)
    assert b.distance / b.radius == pytest.approx(a.distance / a.radius)
    # The same shape point lands on the same pixel in both views.
    np.testing.assert_allclose(b.project(3 * V[:10] + [5, 0, 1])[0], a.project(V[:10])[0], atol=1e-6)


@pytest.mark.gui
def test_rendered_frame_agrees_with_projection_and_picking(o3d_pool):
    """Where Open3D draws a vertex is where the Python camera projects it and where a click picks it."""
    V, F = torus()
    cam = _camera(V)
    cam.orbit(60, -80)
    r = o3d_pool.acquire()
    try:
        r.set_lit(False)
        r.set_mesh(V, F, np.full((len(V), 3), 0.5))
        picker = Picker(V, F)
        px, z = cam.project(V)
        # A front-facing vertex away from the silhouette.
        cand = [
            v for v in np.argsort(np.linalg.norm(px - [400, 300], axis=1))[:300] if picker.pick(*cam.ray(*px[v])) == v
        ]
        v = int(cand[0])
        r.set_markers(V[[v]], np.array([[1.0, 0.0, 0.0]]), 0.03)
        img = r.render(cam).astype(int)
        red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
        ys, xs = np.nonzero(red)
        assert len(xs) > 10
        np.testing.assert_allclose([xs.mean(), ys.mean()], px[v], atol=1.5)
    finally:
        o3d_pool.release(r)


def test_picker_nearest_corner_and_miss():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    F = np.array([[0, 1, 2]])
    p = Picker(V, F)
    assert p.pick(np.array([0.8, 0.1, 1.0]), np.array([0, 0, -1.0])) == 1
    assert p.pick(np.array([0.1, 0.7, 1.0]), np.array([0, 0, -1.0])) == 2
    assert p.pick(np.array([2.0, 2.0, 1.0]), np.array([0, 0, -1.0])) is None
    vis = p.visible(np.array([0.2, 0.2, 1.0]), np.array([[0.2, 0.2, 0.0], [0.2, 0.2, -1.0]]), 1e-6)
    assert vis.tolist() == [True, False]


def test_inverse_map_bijection_non_injective_and_not_onto():
    rng = np.random.default_rng(1)
    Vs = rng.normal(size=(50, 3))
    perm = rng.permutation(50)
    inv = inverse_map(perm, Vs)
    np.testing.assert_array_equal(perm[inv], np.arange(50))
    # Target vertices 0..9 all map to source 3; sources 10..49 are hit once; 0..9 except 3 never.
    p2p = np.concatenate([np.full(10, 3), np.arange(10, 50)])
    inv = inverse_map(p2p, Vs)
    assert p2p[inv[3]] == 3 and inv[3] == 0  # first preimage
    for i in [0, 1, 2, 4, 9]:
        hit = p2p[inv[i]]  # the nearest source vertex that has a preimage
        images = np.unique(p2p)
        assert hit == images[np.argmin(np.linalg.norm(Vs[images] - Vs[i], axis=1))]


class _FakeShape:
    def __init__(self, n, shift=0):
        self.n_vertices = n
        self.n_file_vertices = n
        self.clean_to_file = (np.arange(n) + shift) % n
        self.file_to_clean = np.argsort(self.clean_to_file)
        self.vertices = np.zeros((n, 3))


@pytest.mark.gui
def test_model_landmark_commands_and_file_indices(qapp):
    from corrkit_app.model import SessionModel

    m = SessionModel()
    m.set_pair(_FakeShape(20, shift=3), _FakeShape(30))
    changes = []
    m.landmarksChanged.connect(lambda: changes.append(1))
    a = m.add_landmark(0, 5)
    assert (a.source, a.target, a.name) == (3, 5, "1")  # stored as file indices
    assert m.landmark_clean(0).tolist() == [0]
    with pytest.raises(LandmarkError, match="already holds"):
        m.add_landmark(0, 6)
    b = m.add_landmark(1, 6, name="tip")
    m.rename_landmark(a.uid, "base")
    with pytest.raises(LandmarkError, match="already named"):
        m.rename_landmark(b.uid, "base")
    m.move_landmark(b.uid, 1, 9)
    with pytest.raises(LandmarkError, match="already holds"):
        m.move_landmark(b.uid, 0, 0)
    m.delete_landmark(a.uid)
    assert [(lm.name, lm.target) for lm in m.landmarks] == [("tip", 9)] and m.dirty
    texts = [m.undo_stack.text(i) for i in range(m.undo_stack.count())]
    assert texts == [
        "add landmark 1",
        "add landmark tip",
        "rename landmark 1 to base",
        "move landmark tip on the target",
        "delete landmark base",
    ]
    while m.undo_stack.canUndo():
        m.undo_stack.undo()
    assert m.landmarks == [] and not m.dirty and len(changes) >= 10
    m.set_landmarks(np.array([[1, 1], [2, 2], [4, 4]]), ["x", "", "x"])
    assert [lm.name for lm in m.landmarks] == ["x", "1", "2"]
    with pytest.raises(LandmarkError):
        m.set_landmarks(np.array([[1, 1], [1, 2]]))
    with pytest.raises(LandmarkError, match="only 20 vertices"):
        m.set_landmarks(np.array([[25, 1]]))
    m.mark_saved()
    assert not m.dirty


def test_autosave_file_round_trip(tmp_path, monkeypatch):
    from corrkit_app import autosave

    monkeypatch.setenv("CORRKIT_AUTOSAVE_DIR", str(tmp_path))
    p = autosave.autosave_path("a/one.off", "b/two.ply")
    assert p.parent == tmp_path and p.name.startswith("one--two-") and p.suffix == ".json"
    assert autosave.autosave_path("b/two.ply", "a/one.off") != p
    autosave.write_autosave(p, {"landmarks": [1, 2]})
    assert autosave.read_autosave(p)["landmarks"] == [1, 2]
    p.write_text("{broken")
    assert autosave.read_autosave(p) is None
    assert list(tmp_path.glob("*.tmp")) == []


def test_has_boundary():
    from corrkit_app.renderer import has_boundary

    V, F = torus()
    assert not has_boundary(F)
    assert has_boundary(F[1:])
