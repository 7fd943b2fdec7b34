"""Point clouds and partial maps in the app: Open3D points, picking and landmarks on them, point
size, and the grey of target points without a counterpart (``-1``).

Screenshots for a person to look at: ``tests/artifacts/app_point_cloud.png`` (a torus cloud and a
permuted, stretched copy) and ``tests/artifacts/app_partial.png`` (a mesh cut to 70 % against its
full shape, with a map whose cut-away region is ``-1``).
"""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import ARTIFACTS, click_vertex, front_vertex, open_and_wait, torus

pytestmark = pytest.mark.gui


def _write_xyz(path, V):
    path.write_text("\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=float).tolist()) + "\n")


@pytest.fixture(scope="module")
def cloud_pair(tmp_path_factory):
    """``(source.xyz, target.xyz, gt.txt, perm)``: a torus as points and a permuted, stretched copy."""
    folder = tmp_path_factory.mktemp("clouds")
    V, _ = torus(60, 30)
    perm = np.random.default_rng(3).permutation(len(V))
    _write_xyz(folder / "torus_src.xyz", V)
    _write_xyz(folder / "torus_tgt.xyz", V[perm] * np.array([1.25, 1.0, 1.0]))
    np.savetxt(folder / "gt.txt", perm, fmt="%d", header="index-base: 0", comments="# ")
    return folder / "torus_src.xyz", folder / "torus_tgt.xyz", folder / "gt.txt", perm


def _dark_fraction(frame) -> float:
    return float((frame.min(axis=2) < 200).mean())


def test_a_point_cloud_pair_loads_as_points_with_picking_and_size(qtbot, window, cloud_pair):
    src, tgt, gt, perm = cloud_pair
    open_and_wait(qtbot, window, src, tgt, map=gt)
    m = window.model
    assert m.source.is_point_cloud and m.target.is_point_cloud and m.source.n_vertices == 1800
    window.render_all()
    for view in window.views:
        assert view.is_point_cloud and view.info == "1800 points"
        assert _dark_fraction(view.frame) > 0.05  # the points cover part of the frame
    # picking a target point shows its match (the map is the ground truth)
    tv = window.views[1]
    j = front_vertex(tv)
    click_vertex(qtbot, tv, j)
    s, t, side = window.interaction.pick
    assert (side, t) == (1, j) and s == int(perm[j])
    # a click between points still lands on the surface; beside the shape it misses
    px, _ = tv.camera.project(tv.vertices[[j]])
    near = tv.pick_pixel(px[0, 0] + 1.5, px[0, 1] + 1.5)
    assert near is not None and np.linalg.norm(tv.vertices[near] - tv.vertices[j]) < 0.1
    assert tv.pick_pixel(1, 1) is None
    # hidden points are not visible: about half of the torus faces away from the camera
    assert 0.2 < len(tv.visible_vertices()) / tv.vertices.shape[0] < 0.8
    # View > Larger points: the points grow, the covered area with them; Smaller takes it back
    before, size = _dark_fraction(tv.frame), tv.point_size
    window.actions["points_larger"].trigger()
    window.actions["points_larger"].trigger()
    tv.render_now()
    assert tv.point_size == pytest.approx(size * 1.25**2) and _dark_fraction(tv.frame) > 1.1 * before
    for _ in range(3):
        window.actions["points_smaller"].trigger()
    tv.render_now()
    assert tv.point_size < size and _dark_fraction(tv.frame) < before


def test_landmarks_on_point_clouds_and_screenshot(qtbot, window, cloud_pair):
    src, tgt, gt, perm = cloud_pair
    open_and_wait(qtbot, window, src, tgt, map=gt)
    m = window.model
    window.actions["landmark_mode"].setChecked(True)
    s = front_vertex(window.views[0])
    t = front_vertex(window.views[1])
    click_vertex(qtbot, window.views[0], s)
    assert window.interaction.pending[:2] == (0, s)
    click_vertex(qtbot, window.views[1], t)
    assert window.interaction.pending is None
    assert [(lm.source, lm.target) for lm in m.landmarks] == [(m.file_index(0, s), m.file_index(1, t))]
    for v in window.views:
        v.camera.orbit(0, -60)
    window.views[0].cameraChanged.emit()
    ARTIFACTS.mkdir(exist_ok=True)
    assert window.save_screenshot(ARTIFACTS / "app_point_cloud.png")


@pytest.fixture(scope="module")
def partial_pair(tmp_path_factory):
    """``(part.off, full.off, map.txt, kept)``: the bumpy torus cut to 70 % (source) and the whole
    torus (target); the map is the identity on the kept part and -1 on the rest."""
    from meshes import bumpy_torus, write_off

    from corrkit.derive import cut_by_plane
    from corrkit.mapio import write_p2p

    folder = tmp_path_factory.mktemp("partial")
    V, F = bumpy_torus(60, 30)
    Vc, Fc, kept = cut_by_plane(V, F, 0.7, direction=np.array([1.0, 0.3, 0.0]))  # a C seen from above
    write_off(folder / "part.off", Vc, Fc)
    write_off(folder / "full.off", V, F)
    p2p = -np.ones(len(V), np.int64)
    p2p[kept] = np.arange(len(kept))
    write_p2p(folder / "map.txt", p2p)
    return folder / "part.off", folder / "full.off", folder / "map.txt", kept


def test_unmatched_target_vertices_are_grey(qtbot, window, partial_pair):
    from corrkit.export import UNMATCHED_GREY

    part, full, map_path, kept = partial_pair
    open_and_wait(qtbot, window, part, full, map=map_path)
    m = window.model
    assert (m.p2p < 0).sum() == m.target.n_vertices - len(kept)
    tv = window.views[1]
    cols = np.asarray(tv.colors)
    grey = np.all(np.abs(cols - UNMATCHED_GREY) < 1e-9, axis=1)
    unmatched = np.ones(m.target.n_vertices, bool)
    unmatched[kept] = False
    np.testing.assert_array_equal(grey, unmatched)
    # the matched part keeps the source's colours
    np.testing.assert_allclose(cols[kept], np.asarray(window.views[0].colors), atol=1e-9)
    # picking an unmatched target vertex says it has no counterpart instead of failing
    j = int(np.flatnonzero(unmatched)[0])
    window.interaction.explore(1, j)
    assert "no counterpart" in window.status_label.text()
    for v in window.views:
        v.camera.orbit(0, -60)
    window.views[0].cameraChanged.emit()
    ARTIFACTS.mkdir(exist_ok=True)
    assert window.save_screenshot(ARTIFACTS / "app_partial.png")
