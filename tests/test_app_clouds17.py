"""The correction loop matches clouds the way Run does, and the pipeline panel offers ``cloud_normals`` (round 17).

Truths from outside the app: which normals the Run kept (forced here by patching the choice), the
core's :func:`corrkit.cloud_normals.gate_shape` and the declaration :data:`corrkit.cloud_normals.CLOUD_NORMALS`."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait, torus
from workbench_fixtures import choose_refiner, wait_until_idle

pytestmark = pytest.mark.gui




def _rematched(qtbot, w) -> None:
    c = w.app.correction
    qtbot.waitUntil(lambda: c.last_job is not None and not c.running, timeout=600000)
    qtbot.wait(20)


@pytest.mark.parametrize("wide", [False, True])
def test_a_click_after_a_run_rematches_on_the_normals_the_run_kept(qtbot, make_window, clean_clouds, monkeypatch,
                                                                    wide):
    import corrkit_app.cloud_choice as cc

    calls = []

    def forced(gate_confidence, wide_confidence):  # the choice is forced: the test knows which map is kept
        calls.append((gate_confidence, wide_confidence))
        return wide

    monkeypatch.setattr(cc, "keeps_second", forced)
    w = make_window(auto_rematch=True)
    open_and_wait(qtbot, w, *clean_clouds)
    wb, m, c = w.workbench, w.model, w.app.correction
    choose_refiner(w, "zoomout", k_max=30)
    wb.panel.run_button.click()
    wait_until_idle(qtbot, wb)
    assert len(calls) == 1
    S, T = wb.controller.last.shapes
    assert (S.normal_neighbours, T.normal_neighbours) == ((12, 12) if wide else (6, 6))
    assert (S is m.source) == wide  # the PCA of 12's shapes are the model's own
    m.add_landmark(3, 5)  # a click: one re-match
    _rematched(qtbot, w)
    session = c._session
    assert session.source is S and session.target is T  # before: always the model's (PCA of 12) shapes
    assert len(calls) == 1  # no second match (no choice) per click
    assert m.p2p[5] == 3


def test_before_any_run_a_click_rematches_on_the_settings_first_match(qtbot, make_window, clean_clouds):
    from corrkit.cloud_normals import gate_shape

    w = make_window(auto_rematch=True)
    open_and_wait(qtbot, w, *clean_clouds)
    m, c, panel = w.model, w.app.correction, w.workbench.panel
    choose_refiner(w, "zoomout", k_max=30)
    m.add_landmark(3, 5)
    _rematched(qtbot, w)
    S = c._session.source
    assert S is not m.source and S.normal_neighbours == gate_shape(m.source).normal_neighbours == 6
    panel.cloud_normals_editor.set_value("pca12")
    m.add_landmark(10, 12)
    _rematched(qtbot, w)
    assert c._session.source is m.source and c._session.target is m.target


def test_the_panel_offers_cloud_normals_from_its_declaration(qtbot, window, tmp_path):
    from corrkit.cloud_normals import CLOUD_NORMALS, CLOUD_NORMALS_HELP, DEFAULT_CLOUD_NORMALS
    from corrkit.samples import sample_pair

    panel = window.workbench.panel
    editor = panel.cloud_normals_editor
    combo = editor.widget
    assert [combo.itemText(i) for i in range(combo.count())] == list(CLOUD_NORMALS)
    assert editor.value() == DEFAULT_CLOUD_NORMALS == panel.settings().cloud_normals
    assert CLOUD_NORMALS_HELP in editor.toolTip()
    assert "cloud_normals" not in panel.preset()  # the default: presets as before
    editor.set_value("gate")
    assert panel.settings().cloud_normals == "gate" and panel.preset()["cloud_normals"] == "gate"
    path = panel.save_preset(tmp_path / "p.json")
    panel.reset_defaults()
    assert panel.settings().cloud_normals == DEFAULT_CLOUD_NORMALS
    panel.load_preset(path)
    assert panel.settings().cloud_normals == "gate"
    files = sample_pair()
    open_and_wait(qtbot, window, files["source"], files["target"])
    assert "--cloud-normals gate" in window.workbench.command()
    editor.set_value(DEFAULT_CLOUD_NORMALS)
    assert "--cloud-normals" not in window.workbench.command()


def test_the_eigenbasis_child_solves_a_gate_shape_with_its_own_normals(tmp_path, monkeypatch):
    from corrkit.shape import Shape
    from corrkit_app.spectral_worker import _solve_in_child

    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    V, _ = torus(30, 15)
    np.savetxt(tmp_path / "c.xyz", V)
    gate = Shape.load(tmp_path / "c.xyz").with_normal_neighbours(6)
    keys = _solve_in_child([gate], 10, lambda: False, 300.0)
    assert keys == [gate.content_key]  # before: the child solved the PCA of 12's (another key)
