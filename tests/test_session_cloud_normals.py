"""A session of a point-cloud pair records the ``cloud_normals`` setting its map was made with, and
reopening it (core, ``corrkit match --export``, the app) puts that setting back; mesh sessions hold no
such key (their files are unchanged)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from app_fixtures import _write_off, torus


def _bundle(source_path, target_path, cloud_normals):
    from corrkit.export import MatchBundle
    from corrkit.shape import Shape

    S, T = Shape.load(source_path), Shape.load(target_path)
    p2p = np.arange(T.n_vertices) % S.n_vertices
    return MatchBundle(S, T, p2p, cloud_normals=cloud_normals)


def test_a_cloud_session_keeps_its_setting_and_a_mesh_session_has_none(clean_clouds, tmp_path):
    from corrkit.session import bundle_from_session, read_session, write_session

    src, tgt = clean_clouds
    path = write_session(tmp_path / "cloud.json", _bundle(src, tgt, "gate"))
    assert json.loads(path.read_text())["cloud_normals"] == "gate"
    session = read_session(path)
    assert session.cloud_normals == "gate" and bundle_from_session(session).cloud_normals == "gate"

    V, F = torus(12, 8)
    for name in ("a.off", "b.off"):
        _write_off(tmp_path / name, V, F)
    mesh = write_session(tmp_path / "mesh.json", _bundle(tmp_path / "a.off", tmp_path / "b.off", "gate"))
    assert "cloud_normals" not in json.loads(mesh.read_text())  # meshes never use it
    assert read_session(mesh).cloud_normals is None


def test_a_session_with_an_unknown_setting_is_refused_with_the_choices(clean_clouds, tmp_path):
    from corrkit.errors import CorrkitError
    from corrkit.session import read_session, write_session

    path = write_session(tmp_path / "s.json", _bundle(*clean_clouds, "gate"))
    data = json.loads(path.read_text())
    data["cloud_normals"] = "pca99"
    path.write_text(json.dumps(data))
    with pytest.raises(CorrkitError, match=r"cloud_normals is 'pca99', not one of choose, gate, pca12"):
        read_session(path)


@pytest.mark.gui
def test_corrkit_matchs_session_of_a_cloud_pair_reopens_with_its_setting(qtbot, make_window, clean_clouds,
                                                                         tmp_path):
    from corrkit.cli import main

    src, tgt = clean_clouds
    out = tmp_path / "exp"
    assert main(["match", str(src), str(tgt), "--cloud-normals", "pca12", "--refine", "zoomout", "--set",
                 "k_max=30", "--export", str(out), "--quiet"]) == 0
    (session,) = out.glob("*_session.json")
    assert json.loads(session.read_text())["cloud_normals"] == "pca12"

    w = make_window()
    assert w.workbench.panel.settings().cloud_normals == "choose"  # the default before the session
    w.workbench.open_session(session)
    qtbot.waitUntil(lambda: not w.loading, timeout=60000)
    assert w.model.p2p is not None
    assert w.workbench.panel.settings().cloud_normals == "pca12"
    assert "--cloud-normals pca12" in w.workbench.command()
