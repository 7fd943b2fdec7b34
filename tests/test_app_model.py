"""The app's plain-Python model without Qt: session, undo, clicks, colours, loading, runs, autosave state.

Nothing here makes a QApplication; a :class:`corrkit_app.dispatch.CallQueue` stands in for the
Qt event loop, and the first test checks that the model never imports PySide6.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from corrkit.errors import CorrkitError, LandmarkError

MODEL_MODULES = (
    "app_model", "model", "commands", "dispatch", "tasks", "interaction", "coloring", "loading",
    "session_state", "run_controller", "files", "autosave", "colors", "camera", "geodesic", "spectral_worker",
    "correction",
)


def test_model_modules_never_import_qt():
    code = (
        "import sys\n"
        + "".join(f"import corrkit_app.{m}\n" for m in MODEL_MODULES)
        + "from corrkit_app.app_model import AppModel\n"
        "from corrkit_app.dispatch import CallQueue\n"
        "AppModel(CallQueue(), eigen_k=0)\n"
        "print('QT', sorted(k for k in sys.modules if k.startswith(('PySide6', 'shiboken', 'pyqtgraph'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "QT []" in out.stdout, out.stdout


class _FakeShape:
    def __init__(self, n, shift=0):
        self.n_vertices = n
        self.n_file_vertices = n
        self.clean_to_file = (np.arange(n) + shift) % n
        self.file_to_clean = np.argsort(self.clean_to_file)
        self.vertices = np.random.default_rng(n).normal(size=(n, 3))


def _session(n_source=20, n_target=30, shift=3):
    from corrkit_app.model import SessionModel

    m = SessionModel()
    m.set_pair(_FakeShape(n_source, shift=shift), _FakeShape(n_target))
    return m


def test_model_landmark_commands_and_file_indices():
    m = _session()
    changes = []
    m.events.landmarks.connect(lambda: changes.append(1))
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
    while m.undo_stack.can_undo():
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


def test_command_stack_push_undo_redo_attach():
    from corrkit_app.commands import CallCommand, CommandStack

    log, state = [], {"x": 0}

    def setter(v):
        return lambda: (state.__setitem__("x", v), log.append(v))

    s = CommandStack()
    fired = []
    s.changed.connect(lambda: fired.append(1))
    s.push(CallCommand("one", setter(1), setter(0)))
    s.push(CallCommand("two", setter(2), setter(1)))
    assert state["x"] == 2 and s.undo_text() == "two" and not s.can_redo()
    s.undo()
    assert state["x"] == 1 and s.redo_text() == "two"
    s.push(CallCommand("three", setter(3), setter(1)))  # drops the undone "two"
    assert s.count() == 2 and [s.text(i) for i in range(2)] == ["one", "three"]
    s.attach(CallCommand("follow-up", setter(4), setter(3)))
    assert state["x"] == 4 and s.count() == 2
    s.undo()  # one undo takes the follow-up and "three" back, in reverse order
    assert state["x"] == 1 and log[-2:] == [3, 1]
    s.redo()
    assert state["x"] == 4
    s.undo()
    s.attach(CallCommand("alone", setter(9), setter(1)))  # the newest step is undone: pushed, not attached
    assert s.count() == 2 and s.text(1) == "alone"
    s.clear()
    assert not s.can_undo() and fired


def test_undo_restores_the_map_together_with_the_landmark_edit():
    m = _session()
    first = np.zeros(30, np.int64)
    m.set_map(first, "computed")
    maps = []
    m.events.map.connect(lambda: maps.append(m.p2p))
    m.add_landmark(2, 3)
    rematched = np.arange(30) % 20
    m.commit_map(rematched, "re-matched")  # the map that follows from the edit joins it
    assert m.undo_stack.count() == 1 and m.map_label == "re-matched"
    m.undo_stack.undo()
    assert m.landmarks == [] and m.p2p is first and m.map_label == "computed"
    m.undo_stack.redo()
    assert len(m.landmarks) == 1 and np.array_equal(m.p2p, rematched) and len(maps) == 3


def test_interaction_explore_add_move_escape():
    from corrkit_app.interaction import Interaction, Pending, Pick, landmark_at

    m = _session(20, 20, shift=0)
    m.set_map(np.arange(20)[::-1].copy(), "reversed")
    it = Interaction(m)
    said, changed = [], []
    it.events.status.connect(said.append)
    it.events.changed.connect(lambda: changed.append(1))
    it.click(1, 4)
    assert it.pick == Pick(15, 4, 1) and "target vertex 4 → source vertex 15" in said[-1]
    it.click(0, 2)  # source side: the inverse map
    assert it.pick == Pick(2, 17, 0)
    m.set_map(np.zeros(20, np.int64), "constant")  # the explored point follows a new map
    # nothing maps to or near source 2 (corrkit.partial.source_without_counterpart): no counterpart
    assert it.pick == Pick(2, None, 0) and "no counterpart (no target vertex maps to or near it)" in said[-1]
    near = np.arange(20)[::-1].copy()
    near[near == 2] = 4  # source 4 is source 2's nearest vertex: 2 is missed but near the image
    m.set_map(near, "misses source 2")
    assert it.pick == Pick(2, 15, 0) and "nearest preimage; it maps to source 4" in said[-1]
    it.miss(0)
    assert it.pick is None
    # landmark mode: first click waits, a second click on the same side replaces it, the other side adds
    it.set_landmark_mode(True)
    it.click(0, 3)
    assert it.pending == Pending(0, 3) and "now click its match on the target" in said[-1]
    it.click(0, 5)
    assert it.pending == Pending(0, 5)
    verts, cols, scales, labels = it.markers(0)
    assert verts.tolist() == [5] and scales.tolist() == [1.3] and labels == []
    it.click(1, 7)
    assert it.pending is None and [(lm.source, lm.target) for lm in m.landmarks] == [(5, 7)]
    # a used vertex is refused, and the half-made pair is gone
    it.click(0, 5)
    with pytest.raises(LandmarkError, match="already holds"):
        it.click(1, 8)
    assert it.pending is None and len(m.landmarks) == 1
    # clicking a marker selects its landmark; move mode moves the selected side on the next click
    hit = m.landmarks[0]
    it.click(1, 7, hit)
    assert m.selected_uid == hit.uid and it.pending is None
    it.set_move(0)
    it.click(1, 9)  # the wrong side: nothing moves
    assert m.landmarks[0].source == 5 and "Click on the source" in said[-1]
    it.click(0, 11)
    assert m.landmarks[0].source == 11 and it.move_side is None
    verts, cols, scales, labels = it.markers(0)
    assert verts.tolist() == [11] and scales.tolist() == [1.6] and labels[0][1] == "1"
    it.set_move(1)
    m.select(None)  # losing the selection leaves move mode
    assert it.move_side is None
    it.click(0, 1)
    it.escape()
    assert it.pending is None and it.pick is None and said[-1] == "Cancelled." and changed
    # the hit test: a marker covers vertices within its radius
    V = np.array([[0, 0, 0], [0.5, 0, 0], [3, 0, 0]], float)
    assert landmark_at(V, np.array([0]), 1, 0.6) == 0 and landmark_at(V, np.array([0]), 2, 0.6) is None


def _load(app, q, *args, **kwargs):
    app.loader.open_pair(*args, **kwargs)
    assert q.wait_until(lambda: not app.loader.loading, 60)
    assert app.session.has_pair


def test_loading_colours_and_error_legend_without_qt(app_model, mesh_pair):
    from corrkit.evaluation import mean_geodesic_error
    from corrkit.geodesics import geodesic_solver

    app, q = app_model
    said = []
    app.loader.events.status.connect(said.append)
    _load(app, q, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    m, c = app.session, app.colouring
    assert said[-1].startswith("Loaded torus_src (800 vertices)")
    # correspondence colours: every target vertex shows its true source vertex's colour
    np.testing.assert_array_equal(c.target_view_colors, c.source_colors[mesh_pair.perm])
    assert c.legend().kind == "correspondence"
    with pytest.raises(CorrkitError, match="no colour mode"):
        c.set_mode("rainbow")
    wrong = np.roll(m.display_map, 3)
    m.set_map(wrong, "rolled")
    c.set_mode("error")
    assert c.legend().text == "Computing geodesic errors…"
    assert q.wait_until(lambda: c.errors is not None, 60)
    mean = mean_geodesic_error(wrong, m.gt.source, m.gt.target, distances=geodesic_solver(m.source),
                               area=m.source.area)
    assert c.errors.mean == pytest.approx(mean, rel=1e-12) and mean > 0.01
    legend = c.legend()
    assert legend.kind == "error" and f"mean {mean:.4f} over 800 ground-truth points" in legend.text
    assert c.target_view_colors is c.errors.colors
    # a new map drops the cached values; clearing the ground truth falls back to correspondence
    m.set_map(mesh_pair.perm.copy(), "exact")
    assert c.errors is None
    m.set_ground_truth(None)
    assert c.mode == "correspondence" and not c.available("error")


def test_ground_truth_rows_are_kept_and_averaged(app_model, mesh_pair, tmp_path):
    """FAUST's .vts files name some target vertices on several rows: every row counts in the mean."""
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import geodesic_solver

    app, q = app_model
    _load(app, q, mesh_pair.source, mesh_pair.target, map=mesh_pair.gt)
    m, c = app.session, app.colouring
    tv = np.r_[np.arange(0, 800, 3), [0, 0, 3]]  # three repeated rows
    sv, tt = tmp_path / "torus_src.vts", tmp_path / "torus_tgt.vts"
    np.savetxt(sv, mesh_pair.perm[tv] + 1, fmt="%d")
    np.savetxt(tt, tv + 1, fmt="%d")
    app.loader.load_ground_truth([tt, sv])  # either order: the names say which is which
    assert m.gt.n_rows == len(tv) and app.loader.gt_paths == [sv, tt]
    wrong = np.roll(m.p2p, 5)
    m.set_map(wrong, "rolled")
    c.set_mode("error")
    assert q.wait_until(lambda: c.errors is not None, 60)
    rows = geodesic_errors(wrong, m.gt.source, m.gt.target, distances=geodesic_solver(m.source), area=m.source.area)
    np.testing.assert_allclose(c.errors.errors, rows, rtol=1e-12)
    assert c.errors.mean == pytest.approx(rows.mean()) and c.errors.count == len(tv)
    # per vertex: the mean of its rows, spread to the nearest covered vertex elsewhere
    assert c.errors.per_vertex[0] == pytest.approx(rows[np.flatnonzero(tv == 0)].mean())
    assert np.isfinite(c.errors.per_vertex).all()


def test_pick_error_read_out(app_model, mesh_pair):
    app, q = app_model
    _load(app, q, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    it, m = app.interaction, app.session
    m.set_map(np.roll(mesh_pair.perm, 1), "rolled")
    it.explore(1, 10)
    assert "geodesic error …" in it.pick_text()
    assert q.wait_until(lambda: it.pick_error is not None, 30)
    from corrkit.geodesics import geodesic_distances_from

    d = geodesic_distances_from(m.source, [mesh_pair.perm[10]])[0, m.p2p[10]]
    assert it.pick_error == pytest.approx(d / np.sqrt(m.source.area), rel=1e-9) and it.pick_error > 0


def test_run_controller_without_qt(app_model, mesh_pair):
    from corrkit.registry import registry
    from corrkit_app.run_settings import RunSettings, eigenpairs_needed

    app, q = app_model
    _load(app, q, mesh_pair.source, mesh_pair.target, gt=[mesh_pair.gt])
    reg = registry()
    s = RunSettings("fmap", reg.get("initialiser", "fmap").resolve({}), "zoomout",
                    reg.get("refiner", "zoomout").resolve({"k_max": 40, "k_step": 5}), "zo")
    assert eigenpairs_needed(s) == max(s.init_params["descriptor_k"], s.init_params["k"], 40)
    runs, m = app.runs, app.session
    seen = []
    runs.events.step_applied.connect(lambda res: seen.append((res.state.step, m.p2p is res.p2p)))
    runs.step(s)
    assert q.wait_until(lambda: runs.last is not None, 120) and runs.mode == "paused"
    assert seen == [(0, True)] and runs.last.errors_exact and len(runs.last.errors) == 800
    runs.run()
    assert q.wait_until(lambda: runs.active is None, 120)
    assert [st for st, _ in seen] == [0, 1, 2] and all(same for _, same in seen) and runs.last.state.final
    assert runs.last.mean_error == pytest.approx(runs.history[-1]["mean_error"])
    # the worker's errors coloured each step: the colouring holds the last step's values
    assert app.colouring.errors is not None and app.colouring.errors.key == (id(m.p2p), id(m.gt))
    # a landmark edit makes the initial map stale
    stale = []
    runs.events.stale.connect(stale.append)
    m.add_landmark(1, 2)
    assert runs.stale and stale == [True]
    m.undo_stack.undo()
    assert not runs.stale


def test_autosave_state_round_trip_and_restore_decisions():
    from corrkit_app.session_state import ViewState, belongs_to, build_state, parse_state, restore_landmarks

    m = _session()
    m.set_landmarks(np.array([[1, 2], [3, 4]]), ["a", "b"], undoable=False)
    m.mark_saved()
    m.add_landmark(m.source.file_to_clean[7], 8)
    view = ViewState(cameras=[{"R": [1]}, {"R": [2]}], linked=False, wireframe=True, color_mode="plain")
    data = build_state(m, ("/a/s.off", "/b/t.off"), view)
    assert data["dirty"] and len(data["landmarks"]) == 3 and len(data["saved_landmarks"]) == 2
    fresh = _session()
    assert belongs_to(data, fresh) and not belongs_to(data, _session(21))
    restore = parse_state(data, fresh)
    assert restore.view == view and restore.unsaved
    asked = []
    note = restore_landmarks(restore, fresh, None, lambda q: asked.append(q) or True)
    assert [lm.name for lm in fresh.landmarks] == ["a", "b", "1"] and fresh.dirty and not asked
    assert note == "3 unsaved landmarks"
    # with a landmark file given, unsaved autosaved edits are offered, and "no" keeps the file's
    from pathlib import Path

    given = _session()
    given.set_landmarks(np.array([[5, 5]]), ["file"], undoable=False)
    given.mark_saved()
    assert restore_landmarks(restore, given, [Path("given.txt")], lambda q: asked.append(q) or False) is None
    assert "3 unsaved landmarks" in asked[-1] and [lm.name for lm in given.landmarks] == ["file"]
    # damaged: a landmark outside the mesh
    data["landmarks"][0]["source"] = 99
    with pytest.raises(ValueError, match="out of range"):
        parse_state(data, _session())
