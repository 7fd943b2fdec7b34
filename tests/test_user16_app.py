"""Findings of round 16's walk through partial scans and point-cloud files in the app
(docs/studies/user16.md), checked in the real window; each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.gui


def _write_xyz(path, V) -> None:
    path.write_text("\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=float).tolist()) + "\n")


def test_a_point_cloud_file_can_be_chosen_in_open_pair_and_dropped_on_the_window(qtbot, window, mesh_pair, tmp_path):
    # File > Open pair listed "Meshes (*.off *.ply *.obj *.stl)", so an .xyz was not shown until the user
    # chose "All files"; dropping a mesh and an .xyz was refused: "cannot open cloud.xyz: unknown file type".
    from corrkit.meshio import read_mesh_file

    cloud = tmp_path / "cloud.xyz"
    _write_xyz(cloud, read_mesh_file(mesh_pair.target).vertices)
    asked = []

    def choose(title, start="", filters=""):
        asked.append(filters)
        return str(mesh_pair.source if len(asked) == 1 else cloud)

    window.files.dialogs.open_file = choose
    window.files.ask_open_pair()
    qtbot.waitUntil(lambda: not window.loading, timeout=60000)
    assert all("*.xyz" in f and "*.pts" in f and "*.pcd" in f for f in asked) and len(asked) == 2
    assert window.model.target.is_point_cloud and not window.model.source.is_point_cloud
    window.files.handle_dropped([cloud, mesh_pair.source])  # the cloud first: it becomes the source
    qtbot.waitUntil(lambda: not window.loading, timeout=60000)
    qtbot.wait(20)
    assert window.model.source.is_point_cloud and not window.model.target.is_point_cloud
    assert window.views[0].info.endswith("points")
