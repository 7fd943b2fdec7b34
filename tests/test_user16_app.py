"""Findings of round 16's walk through partial scans and point-cloud files in the app
(docs/studies/user16.md), checked in the real window; each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest
from app_fixtures import open_and_wait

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


def test_corrkit_app_takes_the_component_options_its_banner_advises(qtbot, make_window, mesh_pair, tmp_path):
    # A mesh of two large pieces opened in the app: the banner said "Use --keep-largest ... to match only the
    # largest", and `corrkit-app A B --keep-largest` was an argparse error (exit 2): only corrkit match had it.
    from meshes import write_off

    from corrkit.meshio import read_mesh_file
    from corrkit_app.main import _cleaning, build_parser

    raw = read_mesh_file(mesh_pair.target)
    V, F = np.asarray(raw.vertices, float), np.asarray(raw.triangles)
    two = tmp_path / "two.off"
    write_off(two, np.vstack([V, V * 0.98 + [5.0, 0, 0]]), np.vstack([F, F + len(V)]))
    plain = build_parser().parse_args([str(mesh_pair.source), str(two)])
    w = make_window()
    open_and_wait(qtbot, w, plain.source, plain.target, **_cleaning(plain))
    assert "2 large connected components" in w.banner.text and "--keep-largest" in w.banner.text
    args = build_parser().parse_args([str(mesh_pair.source), str(two), "--keep-largest", "--min-component", "0.2"])
    assert _cleaning(args) == {"keep_largest_component": True, "min_component": 0.2}
    w2 = make_window()
    open_and_wait(qtbot, w2, args.source, args.target, **_cleaning(args))
    assert w2.model.target.n_vertices == len(V) and w2.model.target.n_file_vertices == 2 * len(V)
    assert "large connected components" not in w2.banner.text
