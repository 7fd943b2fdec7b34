"""Round 17: the app's leftovers from user16 (docs/studies/app17.md): the load banner stays small
at 1000x650 with every note reachable; the source region a partial target's map leaves without a
counterpart is grey and named in the legend and the status bar; a start of low mean confidence gets
a hint to add landmarks; a cloud's landmark spheres grow with its points; a narrow view's home
framing keeps the shape below its two title lines."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import _write_off, open_and_wait, torus

pytestmark = pytest.mark.gui


def _with_non_manifold_edge(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` plus one triangle on the existing edge of face 0 (a non-manifold edge)."""
    a, b = F[0, 0], F[0, 1]
    return np.vstack([V, (V[a] + V[b]) / 2 + [0.0, 0.0, 0.3]]), np.vstack([F, [[a, b, len(V)]]])


@pytest.fixture
def noisy_pair(tmp_path):
    """A torus and a file of two tori, both with a non-manifold edge: three load notes, two of them
    the same note of each file."""
    V, F = torus()
    V1, F1 = _with_non_manifold_edge(V, F)
    V2, F2 = _with_non_manifold_edge(np.vstack([V, V + [3.0, 0.0, 0.0]]), np.vstack([F, F + len(V)]))
    _write_off(tmp_path / "one.off", V1, F1)
    _write_off(tmp_path / "two_pieces.off", V2, F2)
    return tmp_path / "one.off", tmp_path / "two_pieces.off"


def test_the_banner_merges_equal_notes_and_stays_small_at_1000x650(qtbot, window, noisy_pair):
    window.resize(1000, 650)
    open_and_wait(qtbot, window, *noisy_pair)
    qtbot.wait(50)
    banner = window.banner
    assert banner.isVisible()
    # the non-manifold note of both files is one note naming both; the components note stays
    assert len(banner.lines) == 2, banner.lines
    merged = next(line for line in banner.lines if "non-manifold" in line)
    assert merged.startswith("one.off, two_pieces.off: has 1 non-manifold edges")
    assert any("connected components" in line for line in banner.lines)
    assert "with 2 notes" in banner.text
    # capped: at most about a tenth of the window, the views keep the rest
    collapsed = banner.height()
    assert collapsed <= 0.14 * window.height(), (collapsed, window.height())
    # every note is reachable: the whole text is in the banner, and Show all grows it
    assert all(line in banner.text for line in banner.lines)
    assert banner.more_button.isVisible()
    banner.more_button.click()
    qtbot.wait(50)
    assert banner.height() > collapsed and banner.more_button.text() == "Show less"
    banner.more_button.click()
    qtbot.wait(50)
    assert banner.height() == collapsed
    banner.close_button.click()
    assert not banner.isVisible()


def test_merge_equal_notes_keeps_different_notes_apart():
    from corrkit_app.banner import merge_equal_notes

    lines = ["a.off: has 2 non-manifold edges.", "b.off: has 2 non-manifold edges.",
             "b.off: has 3 non-manifold edges.", "Restored from the autosave.", "Restored from the autosave."]
    assert merge_equal_notes(lines) == ["a.off, b.off: has 2 non-manifold edges.", "b.off: has 3 non-manifold edges.",
                                        "Restored from the autosave."]


@pytest.fixture
def cut_files(tmp_path):
    """The bumpy torus and its cut to 70 % of the area (files), with each part vertex's full vertex."""
    from meshes import bumpy_torus

    from corrkit.derive import cut_by_plane

    V, F = bumpy_torus(40, 20)
    Vc, Fc, kept = cut_by_plane(V, F, 0.7, seed=0)
    _write_off(tmp_path / "full.off", V, F)
    _write_off(tmp_path / "part.off", Vc, Fc)
    return tmp_path / "full.off", tmp_path / "part.off", kept


def test_the_source_region_a_partial_target_leaves_is_grey_and_said(qtbot, window, cut_files):
    from corrkit.export import UNMATCHED_GREY
    from corrkit.partial import source_without_counterpart

    full, part, kept = cut_files
    open_and_wait(qtbot, window, full, part)
    window.model.set_map(kept, "the cut's own map")  # part vertex k is full vertex kept[k]: complete, no -1
    qtbot.wait(20)
    colours = window.colouring.source_view_colors
    grey = np.all(np.isclose(colours, UNMATCHED_GREY), axis=1)
    expected = source_without_counterpart(kept, window.model.source.vertices)
    assert expected.sum() > 50 and np.array_equal(grey, expected) and not grey[kept].any()
    legend = window.colouring.legend().text
    assert f"{int(expected.sum())} source vertices with no counterpart" in legend
    # a click on the grey region says so, instead of naming the nearest preimage
    away = int(np.flatnonzero(expected)[0])
    window.interaction.explore(0, away)
    assert window.interaction.pick.target is None
    assert "no counterpart" in window.interaction.pick_text()
    window.interaction.explore(0, int(kept[0]))
    assert "→ target vertex" in window.interaction.pick_text()
    # plain colours stay plain
    window.actions["mode_plain"].trigger()
    assert not np.all(np.isclose(window.colouring.source_view_colors, UNMATCHED_GREY), axis=1).any()


@pytest.mark.parametrize("confidence, hinted", [(0.05, True), (0.6, False)])
def test_a_start_of_low_confidence_gets_a_hint_to_add_landmarks(qtbot, window, mesh_pair, monkeypatch,
                                                                confidence, hinted):
    from workbench_fixtures import wait_for_step

    import corrkit.confidence
    from corrkit_app.start_hint import LOW_START_CONFIDENCE

    # the confidence model is not the point here: every map gets the given confidence
    monkeypatch.setattr(corrkit.confidence, "map_confidence",
                        lambda source, target, p2p, *args, **kwargs: np.full(len(p2p), confidence))
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target)
    assert not window.model.landmarks
    wb = window.workbench
    wb.step()
    wait_for_step(qtbot, wb, 0)
    qtbot.wait(20)
    assert (confidence < LOW_START_CONFIDENCE) == hinted
    text = window.banner.text
    if hinted:
        assert "add 2–3 landmarks (L), or Suggest (S)" in text and f"mean confidence {confidence:.2f}" in text
    else:
        assert "landmarks (L)" not in text


def test_larger_points_do_not_bury_the_landmark_spheres(qtbot, window, tmp_path):
    V, _ = torus()
    cloud = tmp_path / "torus.xyz"
    cloud.write_text("\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()) + "\n")
    open_and_wait(qtbot, window, cloud, cloud)
    window.model.set_landmarks(np.array([(4, 4), (300, 300)]), ["a", "b"])
    window.render_all()
    view = window.views[1]
    assert view.is_point_cloud
    radius, size = view.renderer.scene.markers[2].copy(), view.point_size
    window.actions["points_larger"].trigger()
    window.actions["points_larger"].trigger()
    window.render_all()
    grown = view.point_size / size
    assert grown > 1.5
    # the spheres grow with the points (they stuck out of the points at the fitted size)
    np.testing.assert_allclose(view.renderer.scene.markers[2], radius * grown, rtol=1e-6)
    assert view.marker_radius == pytest.approx(radius.min() * grown)  # what a click on a sphere picks by


def test_a_narrow_views_home_framing_keeps_the_shape_below_its_title_lines(qtbot, window, tmp_path):
    from PySide6.QtGui import QFont, QFontMetrics

    from corrkit_app.view_overlay import title_lines

    V, F = torus()
    V = V * np.array([0.5, 4.0, 0.5])  # a tall shape: the pane's height binds, as for a standing body
    _write_off(tmp_path / "tall_source_with_a_long_name.off", V, F)
    _write_off(tmp_path / "tall_target_with_a_long_name.off", V, F)
    window.resize(1000, 650)
    open_and_wait(qtbot, window, tmp_path / "tall_source_with_a_long_name.off",
                  tmp_path / "tall_target_with_a_long_name.off")
    window.render_all()
    for view in window.views:
        bold = QFont(view.font())
        bold.setBold(True)
        fm = QFontMetrics(bold)
        assert title_lines(fm, view.title, view.info, view.width()) == 2  # the count on the second line
        count_bottom = 6 + fm.lineSpacing() + 2 + 20  # where draw_title's second line ends
        px, _ = view.camera.project(view.vertices)
        top = min(view.image_to_widget(0.0, float(y)).y() for y in px[:, 1])
        assert top >= count_bottom, (top, count_bottom)
        # and the shape still fills the pane's height below the title
        bottom = max(view.image_to_widget(0.0, float(y)).y() for y in px[:, 1])
        assert bottom - top > 0.8 * (view.height() - count_bottom)
