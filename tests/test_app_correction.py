"""Correcting a map: re-matching after landmark edits (maps attached to the edit in the undo history,
every landmark pinned, residuals), suggested landmarks, confidence colours; first without Qt, then in
the window (suggest -> click -> updated map, undo restoring it, screenshots at two sizes)."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import ARTIFACTS, click_on_vertex, open_sample_for_ifm, screen_colours

pytestmark = pytest.mark.usefixtures("warm_sample_cache")  # (the tests are about the window)


def _settings(k_max=40):
    from corrkit_app.run_settings import RunSettings

    return RunSettings("fmap", {}, "ifm", {"k_max": k_max}, f"ifm (k_max={k_max})")


def _pinned(m) -> bool:
    pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1)
    return bool((m.p2p[pairs[:, 1]] == pairs[:, 0]).all())


@pytest.fixture
def sample_model(app_env):
    """A Qt-free AppModel with the bundled sample pair (ground truth, 5 landmarks), re-matching on."""
    from corrkit.samples import sample_pair
    from corrkit_app.app_model import AppModel
    from corrkit_app.dispatch import CallQueue

    files = sample_pair()
    q = CallQueue()
    app = AppModel(q, eigen_k=0, auto_rematch=True)
    app.correction.settings_provider = _settings
    app.loader.open_pair(files["source"], files["target"], gt=[files["gt"]], landmarks=[files["landmarks"]])
    assert q.wait_until(lambda: not app.loader.loading, 60)
    yield app, q
    app.shutdown()


def test_edit_rematches_pins_every_landmark_and_undo_restores_map_and_landmarks(sample_model):
    app, q = sample_model
    m, c = app.session, app.correction
    assert m.p2p is None and not c.running  # loading landmarks is not an edit: nothing runs
    gt = m.gt
    j = 900
    s = gt.source_for_target(j)
    stages = []
    c.events.stage.connect(lambda job, stage: stages.append((stage, m.p2p)))
    m.add_landmark(s, j)  # an edit: re-match (IFM* first, then IFM)
    assert c.running
    assert q.wait_until(lambda: not c.running, 600)
    assert [st for st, _ in stages] == ["fast", "full"] and stages[0][1] is not stages[1][1]
    full = m.p2p
    assert full is stages[1][1] and _pinned(m) and c.up_to_date
    assert len(c.residuals) == 6 and all(r >= 0 for r in c.residuals.values())
    assert c.residual(m.file_index(0, s), m.file_index(1, j)) is not None
    # the maps joined the edit: one undo takes landmarks and map back, redo brings both
    assert m.undo_stack.count() == 1 and m.undo_stack.undo_text() == "add landmark 1"
    m.undo_stack.undo()
    assert len(m.landmarks) == 5 and m.p2p is None and not c.running
    m.undo_stack.redo()
    assert len(m.landmarks) == 6 and m.p2p is full and not c.running  # nothing to re-match
    # a rename is not an edit of the positions: no re-match
    m.rename_landmark(m.landmarks[-1].uid, "hip")
    assert not c.running and m.p2p is full
    # a new edit while a re-match runs cancels it and starts another; only the last one's maps show
    j2 = 300
    m.add_landmark(gt.source_for_target(j2), j2)
    first = c.job
    m.move_landmark(m.landmarks[-1].uid, 1, j2 + 5)
    assert c.job is not first and c.job is not None
    assert q.wait_until(lambda: not c.running, 600)
    assert _pinned(m) and c.up_to_date and c.last_job.key == c.landmark_key()
    assert m.p2p[j2 + 5] == gt.source_for_target(j2)
    # undo of the move: the add's own re-match had been cancelled, so its landmarks are re-matched now
    moved = m.p2p
    m.undo_stack.undo()
    assert m.landmarks[-1].target == m.file_index(1, j2) and c.running
    assert q.wait_until(lambda: not c.running, 600)
    assert _pinned(m) and m.p2p[j2] == gt.source_for_target(j2)
    m.undo_stack.redo()  # the move's maps were attached to it
    assert m.p2p is moved and not c.running


def test_the_full_method_starts_after_the_first_map_was_applied(sample_model, monkeypatch):
    # The worker hands the first map (IFM*) to the owning thread and starts the full method only
    # once it was applied there (the CallQueue applies it when the test processes the queue).
    from corrkit.rematch import PairSession

    app, q = sample_model
    m, c = app.session, app.correction
    seen = []
    real = PairSession._run_stage

    def spy(self, stage, *args):
        seen.append((stage, c.job.applied.is_set(), list(c.job.stages)))
        return real(self, stage, *args)

    monkeypatch.setattr(PairSession, "_run_stage", spy)
    monkeypatch.setattr("corrkit_app.correction.HANDOVER_SECONDS", 600.0)
    gt = m.gt
    m.add_landmark(gt.source_for_target(900), 900)
    assert q.wait_until(lambda: not c.running, 600)
    assert seen == [("fast", False, []), ("full", True, ["fast"])]
    assert _pinned(m) and c.up_to_date


def test_suggestions_and_confidence_without_qt(sample_model):
    app, q = sample_model
    m, c, colouring = app.session, app.correction, app.colouring
    c.rematch(trigger=None)
    assert q.wait_until(lambda: not c.running, 600) and m.p2p is not None
    conf = c.confidence_of(m.p2p)  # the last stage's confidence comes with its map
    assert conf is not None and conf.shape == (m.target.n_vertices,) and 0 <= conf.min() <= conf.max() <= 1
    colouring.set_mode("confidence")
    from corrkit_app.colors import confidence_colors

    np.testing.assert_allclose(colouring.target_view_colors, confidence_colors(conf))
    kind, text, _ = colouring.legend()
    assert kind == "confidence" and f"mean {conf.mean():.2f}" in text
    assert c.suggest() is None  # computed on a worker
    assert q.wait_until(lambda: bool(c.suggestions), 120)
    from corrkit.suggest import suggest_landmarks

    pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1)
    np.testing.assert_array_equal(c.suggestions, suggest_landmarks(m.target, conf, pairs, 5))
    first = c.suggestions[0]
    assert c.suggest() == c.suggestions[1] and first not in m.landmark_clean(1)
    # the interaction waits for the source click of a suggestion, in any mode
    it = app.interaction
    it.suggest(first)
    assert it.suggested == first and not it.landmark_mode
    it.click(1, first + 1)  # a click on the target moves the suggestion
    assert it.suggested == first + 1
    s = m.gt.source_for_target(first + 1)
    it.click(0, s)
    assert it.suggested is None and (m.landmark_clean(0)[-1], m.landmark_clean(1)[-1]) == (s, first + 1)
    assert c.running  # the new pair re-matches
    assert q.wait_until(lambda: not c.running, 600) and _pinned(m)


@pytest.mark.gui
def test_suggest_click_updated_map_and_undo_in_the_window(qtbot, make_window):
    from corrkit_app.colors import SUGGESTION_COLOR
    from corrkit_app.landmark_panel import COL_RESIDUAL

    w = make_window(auto_rematch=True)
    open_sample_for_ifm(qtbot, w)
    m, c, it = w.model, w.app.correction, w.interaction
    assert w.actions["auto_rematch"].isChecked() and not w.actions["suggest"].isEnabled()
    w.actions["rematch_now"].trigger()
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running, timeout=600000)
    before = m.p2p
    assert before is not None and _pinned(m) and w.actions["suggest"].isEnabled()
    assert "Re-matched with the full method" in w.result_label.toolTip()
    # the residuals show in the table
    table = w.landmark_panel.table
    assert all(table.item(r, COL_RESIDUAL).text() != "–" for r in range(table.rowCount()))
    # Suggest: the target view frames the suggested region (the vertex near the middle, the region
    # spanning about a third of the image), marks the vertex, and waits for the source click
    w.actions["suggest"].trigger()
    qtbot.waitUntil(lambda: it.suggested is not None, timeout=120000)
    j = it.suggested
    tv = w.views[1]
    cam = tv.camera
    px, _ = cam.project(tv.vertices[[j]])
    side = min(cam.width, cam.height)
    assert np.linalg.norm(px[0] - [cam.width / 2, cam.height / 2]) < 0.25 * side
    assert j in tv.visible_vertices()
    from corrkit.suggest import RADIUS

    ring = tv.vertices[np.abs(np.linalg.norm(tv.vertices - tv.vertices[j], axis=1) - RADIUS * np.sqrt(m.target.area))
                       < 0.02 * np.sqrt(m.target.area)]
    span = np.ptp(cam.project(ring)[0], axis=0).max() if len(ring) else 0
    assert 0.1 * side < span < 0.9 * side  # the region with its surroundings, not a close-up
    verts, cols, _, labels = it.markers(1)
    assert j in verts.tolist() and np.allclose(cols[verts.tolist().index(j)], SUGGESTION_COLOR)
    assert "?" in [text for _, text, _ in labels]
    assert "click its match on the source" in w.status_label.text()
    # the instruction comes first, inside what a 1300 px window's status bar shows
    label = w.status_label
    assert label.fontMetrics().horizontalAdvance(label.text().split(")")[0]) < label.width()
    # the user finds the matching point on the source and clicks it
    s = m.gt.source_for_target(j)
    sv = w.views[0]
    w.actions["link"].setChecked(False)
    sv.frame_vertex(s, 0.1 * np.sqrt(m.source.area))
    sv.render_now()
    s = click_on_vertex(qtbot, sv, s)  # the vertex under the click (the true match, or its neighbour on a border)
    assert it.suggested is None and len(m.landmarks) == 6
    new = m.landmarks[-1]
    assert new.target == m.file_index(1, j) and new.source == m.file_index(0, s)
    assert np.linalg.norm(m.source.vertices[s] - m.source.vertices[m.gt.source_for_target(j)]) < 0.02 * np.sqrt(
        m.source.area)
    assert c.running  # re-matching at once, off the UI thread
    qtbot.waitUntil(lambda: not c.running, timeout=600000)
    assert c.last_job.stages == ["fast", "full"]
    after = m.p2p
    assert after is not before and after[j] == s and _pinned(m)  # every landmark holds in the map shown
    np.testing.assert_array_equal(w.views[1].colors, w.colouring.target_view_colors)
    # undo restores the map with the landmarks; redo both again
    w.actions["undo"].trigger()
    assert len(m.landmarks) == 5 and m.p2p is before and not c.running
    w.actions["redo"].trigger()
    assert len(m.landmarks) == 6 and m.p2p is after and not c.running
    # Esc cancels a suggestion
    w.actions["suggest"].trigger()
    qtbot.waitUntil(lambda: it.suggested is not None, timeout=120000)
    it.escape()
    assert it.suggested is None


@pytest.mark.gui
@pytest.mark.parametrize("size", [(1600, 900), (1000, 650)])
def test_confidence_colours_screenshot(qtbot, make_window, size):
    """Writes tests/artifacts/app_confidence_WxH.png (the whole window): confidence colours with their
    legend, a suggestion marked; the target's pixels are the confidence colours of its vertices."""
    from corrkit_app.colors import confidence_colors

    w = make_window(auto_rematch=True)
    w.resize(*size)
    open_sample_for_ifm(qtbot, w)
    m, c = w.model, w.app.correction
    for lm in list(m.landmarks)[2:]:
        m.delete_landmark(lm.uid)  # fewer landmarks: a map with unsure regions
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running, timeout=600000)
    w.actions["lit"].setChecked(False)  # flat colours, so pixels can be compared
    w.actions["mode_confidence"].trigger()
    qtbot.waitUntil(lambda: w.colouring.mode == "confidence" and c.confidence_of(m.p2p) is not None,
                    timeout=120000)
    assert w.legend.mode == "confidence" and "mean" in w.legend.text
    w.actions["suggest"].trigger()
    qtbot.waitUntil(lambda: w.interaction.suggested is not None, timeout=120000)
    w.render_all()
    ARTIFACTS.mkdir(exist_ok=True)
    out = ARTIFACTS / f"app_confidence_{size[0]}x{size[1]}.png"
    assert w.grab().save(str(out))
    central = w.centralWidget()
    img = central.grab().toImage()
    tv = w.views[1]
    want = confidence_colors(c.confidence_of(m.p2p))
    cand = tv.visible_vertices()
    rng = np.random.default_rng(0)
    verts = rng.choice(cand, size=min(150, len(cand)), replace=False)
    got = screen_colours(img, w, 1, verts)
    err = np.abs(got - want[verts]).max(axis=1)
    assert np.median(err) < 0.03, np.percentile(err, [50, 80])


def test_the_first_rematch_after_a_run_offers_the_map_shown(sample_model, monkeypatch):
    # flip13: a Run computes its map outside the correction's PairSession, so the first click
    # after it re-fitted with no previous map to compete (a point-cloud pair flipped, 30 -> 252).
    from corrkit.rematch import PairSession

    app, q = sample_model
    m, c = app.session, app.correction
    gt = m.gt
    run_map = np.array([gt.source_for_target(j) or 0 for j in range(m.target.n_vertices)])
    m.set_map(run_map, "IFM, step 9")  # as the Run controller shows its result
    seen = []
    real = PairSession.rematch

    def spy(self, landmarks, *args, **kwargs):
        seen.append(kwargs.get("shown"))
        return real(self, landmarks, *args, **kwargs)

    monkeypatch.setattr(PairSession, "rematch", spy)
    m.add_landmark(gt.source_for_target(900), 900)
    assert q.wait_until(lambda: not c.running, 600)
    assert len(seen) == 1 and np.array_equal(seen[0], run_map)
