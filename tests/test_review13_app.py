"""Round-13 review (docs/studies/review13.md): defects of the app found by running it.

A session written by ``corrkit match --keep-largest`` (or ``--min-component``) records how its meshes
were cleaned; the app reopened it with the default cleaning, so the dropped pieces came back, the
map over them was -1 and a re-save forgot the choice.
"""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import _write_off, torus

from corrkit.shape import Shape


def _two_piece_pair(folder):
    """A torus (800 vertices) and the same torus with a second, smaller torus beside it (200 vertices:
    a quarter of the largest, so the default cleaning keeps it and ``keep_largest_component`` drops it)."""
    V, F = torus()
    v2, f2 = torus(20, 10, R=0.3, r=0.1)
    src, tgt = folder / "one.off", folder / "two.off"
    _write_off(src, V, F)
    _write_off(tgt, np.vstack([V * [1.2, 1.0, 1.0], v2 + [4.0, 0.0, 0.0]]), np.vstack([F, f2 + len(V)]))
    return src, tgt, len(V), len(v2)


@pytest.mark.gui
@pytest.mark.parametrize("cleaning", [{"keep_largest_component": True}, {"min_component": 0.5}])
def test_a_session_reopens_with_its_own_cleaning_and_saves_it_again(qtbot, make_window, tmp_path, cleaning):
    from corrkit.export import MatchBundle, read_session, write_session

    src, tgt, n, n_small = _two_piece_pair(tmp_path)
    source, target = Shape.load(src, **cleaning), Shape.load(tgt, **cleaning)
    assert target.n_vertices == n and target.n_file_vertices == n + n_small
    p2p = np.arange(n)  # the identity: target vertex j -> source vertex j
    path = write_session(tmp_path / "s.json", MatchBundle(source, target, p2p, None, np.zeros((0, 2)), [],
                                                          "fmap", {}, "zoomout", {}, [], **cleaning))

    w = make_window()
    w.workbench.open_session(path)
    qtbot.waitUntil(lambda: not w.loading, timeout=60000)
    m = w.model
    assert m.has_pair and m.target.n_vertices == n  # the dropped piece stays dropped
    np.testing.assert_array_equal(m.p2p, p2p)
    command = w.workbench.command()  # "Copy as command" cleans the meshes the same way
    assert ("--keep-largest" in command) == ("keep_largest_component" in cleaning)
    assert ("--min-component 0.5" in command) == ("min_component" in cleaning)
    again = read_session(w.workbench.save_session(tmp_path / "again.json"))
    assert again.keep_largest_component == bool(cleaning.get("keep_largest_component", False))
    assert again.min_component == cleaning.get("min_component")


def test_the_eigenbasis_child_cleans_the_mesh_as_the_app_loaded_it(tmp_path, monkeypatch):
    """The child process loaded every mesh with the default cleaning: for a mesh loaded with
    ``keep_largest_component`` it solved another mesh's eigenbasis, and the app then solved this one
    on its own thread (eigsh holds the GIL: the window froze)."""
    from corrkit_app.spectral_worker import ensure_eigenbases

    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    _, tgt, n, _ = _two_piece_pair(tmp_path)
    shape = Shape.load(tgt, keep_largest_component=True)
    assert shape.n_vertices == n
    assert ensure_eigenbases([shape], 8) == [shape.content_key]  # the child solved this mesh


@pytest.mark.gui
def test_copy_as_command_keeps_ground_truth_given_as_two_vts_files(qtbot, window, mesh_pair):
    """``corrkit match --gt SRC.vts TGT.vts`` exists since round 12, but "Copy as command" left such
    ground truth out (it wrote --gt only for a single map file)."""
    from app_fixtures import open_and_wait

    vs, vt = mesh_pair.vts
    open_and_wait(qtbot, window, mesh_pair.source, mesh_pair.target, gt=[vs, vt])
    assert window.model.gt is not None
    assert f"--gt {vs.resolve()} {vt.resolve()}" in window.workbench.command()
