"""Qt-light pieces of the app: camera maths, rendering agrees with picking, inverse maps, autosave files."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import torus

from corrkit_app.camera import OrbitCamera
from corrkit_app.picking import Picker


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
    assert b.zoom_factor == pytest.approx(a.zoom_factor)
    # The same shape point lands on the same pixel in both views.
    np.testing.assert_allclose(b.project(3 * V[:10] + [5, 0, 1])[0], a.project(V[:10])[0], atol=1e-6)


def test_a_linked_camera_follows_the_motion_and_keeps_its_own_framing():
    V, _ = torus()
    lead, same, framed = _camera(V), _camera(3 * V + [5, 0, 1]), _camera(3 * V + [5, 0, 1])
    framed.frame_point(framed.home_center + [3.0, 0, 0], np.array([1.0, 0.3, 0.2]), extent=0.5)
    framed_state = framed.relative_state()
    for move in (lambda c: c.orbit(40, 25), lambda c: c.zoom(2), lambda c: c.pan(10, 5), lambda c: c.orbit(-7, 60)):
        before = lead.relative_state()
        R_framed, c_framed, d_framed = framed.R.copy(), framed.center.copy(), framed.distance
        move(lead)
        after = lead.relative_state()
        same.follow_motion(before, after)
        framed.follow_motion(before, after)
        # From the same relative state the follower stays in the leader's state (what a copy gives) ...
        b = _camera(3 * V + [5, 0, 1])
        b.set_relative_state(after)
        np.testing.assert_allclose(same.R, b.R, atol=1e-9)
        np.testing.assert_allclose(same.center, b.center, atol=1e-9)
        assert same.distance == pytest.approx(b.distance)
        # ... and a view framed elsewhere gets the same turn on screen, zoom ratio and pan, not the state.
        Rb, Ra = np.asarray(before["R"]), np.asarray(after["R"])
        np.testing.assert_allclose(framed.R @ R_framed.T, Ra @ Rb.T, atol=1e-9)
        assert framed.distance / d_framed == pytest.approx(after["zoom"] / before["zoom"])
        shift_lead = Rb @ (np.asarray(after["offset"]) - np.asarray(before["offset"]))
        np.testing.assert_allclose(R_framed @ (framed.center - c_framed) / framed.radius, shift_lead, atol=1e-9)
    assert not np.allclose(framed.relative_state()["offset"], lead.relative_state()["offset"])
    assert not np.allclose(framed_state["R"], framed.R)


@pytest.mark.gui
@pytest.mark.parametrize("image", [(800, 600), (517, 389)])
def test_rendered_frame_agrees_with_projection_and_picking(o3d_pool, image):
    """Where Open3D draws a point is where the Python camera projects it and where a click picks it,
    also for an image cropped from the middle of a larger Visualizer (odd sizes: the principal point
    falls between pixels)."""
    V, F = torus()
    r = o3d_pool.acquire(*image)
    try:
        assert r.width >= image[0] and r.height >= image[1]
        cam = OrbitCamera()
        cam.fit(V)
        cam.set_image(*image, *r.principal_point(*image))
        cam.orbit(60, -80)
        r.set_lit(False)
        r.set_mesh(V, F, np.full((len(V), 3), 0.5))
        picker = Picker(V, F)
        px, z = cam.project(V)
        centre = np.array(image) / 2
        # A front-facing vertex away from the silhouette.
        cand = [
            v for v in np.argsort(np.linalg.norm(px - centre, axis=1))[:300] if picker.pick(*cam.ray(*px[v])) == v
        ]
        v = int(cand[0])
        # the marker floats in front of the surface, so that none of it is hidden
        towards_eye = (cam.eye - V[v]) / np.linalg.norm(cam.eye - V[v])
        marker = V[v] + 0.3 * towards_eye
        r.set_markers(marker[None], np.array([[1.0, 0.0, 0.0]]), 0.03)
        img = r.render(cam).astype(int)
        assert img.shape == (image[1], image[0], 3)
        red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
        ys, xs = np.nonzero(red)
        assert len(xs) > 10
        np.testing.assert_allclose([xs.mean(), ys.mean()], cam.project(marker[None])[0][0], atol=0.5)
    finally:
        o3d_pool.release(r)


def test_home_view_fills_panes_of_any_aspect():
    """The home camera fits the shape to the pane: a tall shape fills a tall pane's height, a wide
    pane's height too, and every vertex is inside the image; resizing keeps the zoom relative to it."""
    V, _ = torus()
    tall = np.stack([V[:, 0] * 0.3, V[:, 1] * 2.0, V[:, 2] * 0.3], axis=1)
    for w, h in [(300, 800), (900, 400), (600, 600)]:
        cam = OrbitCamera(width=w, height=h)
        cam.fit(tall)
        px, z = cam.project(tall)
        assert (z > 0).all()
        assert px[:, 0].min() >= 0 and px[:, 0].max() < w and px[:, 1].min() >= 0 and px[:, 1].max() < h
        ext = (px.max(axis=0) - px.min(axis=0)) / [w, h]
        assert max(ext) > 0.85, (w, h, ext)  # one side is filled
        cam.zoom(2)
        z0 = cam.zoom_factor
        cam.set_image(w // 2, h // 3)
        assert cam.zoom_factor == pytest.approx(z0)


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
    """The app finds a source pick's match with corrkit.export.inverse_p2p: exact on a bijection,
    first preimage where several target vertices map to one source vertex, nearest hit vertex where none does."""
    from corrkit.export import inverse_p2p

    rng = np.random.default_rng(1)
    Vs = rng.normal(size=(50, 3))
    perm = rng.permutation(50)
    inv = inverse_p2p(perm, Vs)
    np.testing.assert_array_equal(perm[inv], np.arange(50))
    # Target vertices 0..9 all map to source 3; sources 10..49 are hit once; 0..9 except 3 never.
    p2p = np.concatenate([np.full(10, 3), np.arange(10, 50)])
    inv = inverse_p2p(p2p, Vs)
    assert p2p[inv[3]] == 3 and inv[3] == 0  # first preimage
    for i in [0, 1, 2, 4, 9]:
        hit = p2p[inv[i]]  # the nearest source vertex that has a preimage
        images = np.unique(p2p)
        assert hit == images[np.argmin(np.linalg.norm(Vs[images] - Vs[i], axis=1))]


def test_autosave_file_round_trip(tmp_path, monkeypatch):
    from corrkit_app import autosave

    monkeypatch.setenv("CORRKIT_AUTOSAVE_DIR", str(tmp_path))
    p = autosave.autosave_path("a/one.off", "b/two.ply")
    assert p.parent == tmp_path and p.name.startswith("one--two-") and p.suffix == ".json"
    assert autosave.autosave_path("b/two.ply", "a/one.off") != p
    lms = [{"source": 1, "target": 2, "name": "a", "uid": 0}]
    autosave.write_autosave(p, {"landmarks": lms, "n_source_file_vertices": 5, "n_target_file_vertices": 5})
    assert autosave.read_autosave(p)["landmarks"] == lms
    p.write_text("{broken")
    with pytest.raises(autosave.AutosaveDamaged) as info:  # kept aside, the pair starts fresh
        autosave.read_autosave(p)
    assert not p.exists() and info.value.kept.read_text() == "{broken"
    assert autosave.read_autosave(p) is None
    assert list(tmp_path.glob("*.tmp")) == []


@pytest.mark.gui
def test_back_faces_drawn_only_for_meshes_with_a_border(o3d_pool):
    """Closed meshes skip back faces (a third of the frame time at 50k); a border turns them on."""
    V, F = torus()
    r = o3d_pool.acquire()
    try:
        r.set_mesh(V, F, np.full((len(V), 3), 0.5))
        assert not r.vis.get_render_option().mesh_show_back_face
        r.set_mesh(V, F[1:], np.full((len(V), 3), 0.5))
        assert r.vis.get_render_option().mesh_show_back_face
    finally:
        o3d_pool.release(r)


def test_framing_a_point_looks_at_it_upright_from_its_side():
    """Suggest landmark frames the suggested vertex: centred, seen from the side its normal faces,
    with the home view's up still up, the elevation limited, and the region of the given radius in view."""
    V, _ = torus()
    cam = OrbitCamera(width=600, height=400)
    cam.fit(V)
    up = -cam.home_R[1]
    for normal in ([1.0, 0, 0], [0.3, 0.2, 0.93], up, -up):
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        p = V[17]
        cam.frame_point(p, n, 0.2)
        px, z = cam.project(p[None])
        np.testing.assert_allclose(px[0], [299.5, 199.5], atol=1e-6)
        assert z[0] > 0 and n @ (cam.eye - p) > 0  # the camera is on the side the normal faces
        assert cam.R[1] @ up < 0  # image "down" points against up: upright
        elevation = np.degrees(np.arcsin(np.clip(-cam.R[2] @ up, -1, 1)))
        assert abs(elevation) <= 35 + 1e-6
        edge, _ = cam.project((p + 0.2 * cam.R[0])[None])  # the disc's rim, beside the point
        assert np.linalg.norm(edge[0] - px[0]) == pytest.approx(0.45 * 400 / 2)  # 45% of the smaller side
