"""MeshLab PickPoints (.pp) files: parsing, writing, snapping and pairing (corrkit.pickpoints)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from corrkit.errors import LandmarkError
from corrkit.pickpoints import (
    SnapWarning,
    pair_by_name,
    parse_pp,
    pp_mesh_name,
    read_pp,
    read_pp_pair,
    snap_to_vertices,
    write_pp,
    write_pp_pair,
)
from corrkit.shape import Shape

# The layout MeshLab 2022-2023 writes (attribute order differs between versions).
MESHLAB_TEXT = """<!DOCTYPE PickedPoints>
<PickedPoints>
 <DocumentData>
  <DateTime time="10:12:13" date="2024-03-01"/>
  <User name="someone"/>
  <DataFileName name="torus_src.off"/>
  <templateName name=""/>
 </DocumentData>
 <point y="0.5" x="1.25" active="1" z="-0.125" name="nose"/>
 <point name="chin" active="0" x="0" y="0" z="1e-3"/>
 <point x="-1" y="2" z="3" active="1" name="left ear"/>
</PickedPoints>
"""


def _grid_shape(n: int = 12) -> Shape:
    """A flat unit-spaced grid in the z = 0 plane (mean edge length close to 1.1)."""
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
    F = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return Shape(V, F, name="grid")


def test_parse_meshlab_layout():
    pts = parse_pp(MESHLAB_TEXT)
    assert [p.name for p in pts] == ["nose", "chin", "left ear"]
    np.testing.assert_array_equal(pts[0].position, [1.25, 0.5, -0.125])
    assert [p.active for p in pts] == [True, False, True]


def test_write_then_read_round_trip(tmp_path):
    names = ["a", 'quote " and <tag>', "ü"]
    pos = np.array([[0.1, 0.2, 0.3], [1e-9, -4.0, 5.5], [1 / 3, 2 / 3, 1.0]])
    p = write_pp(tmp_path / "x.pp", names, pos, mesh_file="dir/mesh.ply")
    back = read_pp(p)
    assert [q.name for q in back] == names
    np.testing.assert_array_equal(np.stack([q.position for q in back]), pos)  # repr floats are exact
    assert pp_mesh_name(p) == "mesh.ply"
    assert p.read_text().startswith("<!DOCTYPE PickedPoints>")


@pytest.mark.parametrize(
    "text, words",
    [
        ("not xml at all", "not a valid MeshLab PickPoints"),
        ("<Other/>", "expected <PickedPoints>"),
        ('<PickedPoints><point x="1" y="2" name="a"/></PickedPoints>', "no 'z'"),
        ('<PickedPoints><point x="1" y="b" z="0" name="a"/></PickedPoints>', "non-numeric"),
        (
            '<PickedPoints><point x="1" y="1" z="0" name="a"/><point x="0" y="0" z="0" name="a"/></PickedPoints>',
            "both named 'a'",
        ),
    ],
)
def test_bad_files_raise_clear_errors(text, words):
    with pytest.raises(LandmarkError, match=words):
        parse_pp(text, path="f.pp")


def test_missing_file(tmp_path):
    with pytest.raises(LandmarkError, match="not found"):
        read_pp(tmp_path / "nope.pp")


def test_snap_returns_nearest_file_vertex_and_distance():
    shape = _grid_shape()
    pts = np.array([[2.2, 3.1, 0.0], [5.0, 5.0, 0.3]])
    idx, dist = snap_to_vertices(shape, pts)
    np.testing.assert_array_equal(idx, [2 * 12 + 3, 5 * 12 + 5])
    np.testing.assert_allclose(dist, [np.hypot(0.2, 0.1), 0.3])


def test_snap_warns_when_far_compared_with_edge_length():
    shape = _grid_shape()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        snap_to_vertices(shape, np.array([[3.0, 3.0, 0.5]]))  # half an edge: fine
    with pytest.warns(SnapWarning, match="far from mesh 'grid'.*points far"):
        snap_to_vertices(shape, np.array([[3.0, 3.0, 10.0]]), names=["far"])


def test_snap_maps_to_file_indices():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    F = np.array([[0, 1, 3], [0, 3, 2]])
    # A shape whose cleaned vertex i is file vertex clean_to_file[i] (as after cleaning a file).
    shape = Shape(V, F, clean_to_file=np.array([3, 0, 2, 1]), file_to_clean=np.array([1, 3, 2, 0]))
    idx, _ = snap_to_vertices(shape, np.array([[1.0, 0.0, 0.0]]))
    assert idx.tolist() == [0]  # cleaned vertex 1 is file vertex 0


def test_pair_by_name_keeps_source_order_and_reports_orphans():
    src = parse_pp(MESHLAB_TEXT)
    tgt_text = MESHLAB_TEXT.replace('name="nose"', 'name="tail"')
    names, s, t, notes = pair_by_name(src, parse_pp(tgt_text))
    assert names == ["left ear"]
    np.testing.assert_array_equal(s, [[-1, 2, 3]])
    assert any("nose" in n for n in notes) and any("tail" in n for n in notes)
    assert any("inactive" in n for n in notes)
    with pytest.raises(LandmarkError, match="share no point names"):
        pair_by_name(src, parse_pp(MESHLAB_TEXT.replace('name="left ear"', 'name="x"').replace('"nose"', '"y"')))


def test_pair_files_round_trip_through_shapes(tmp_path):
    shape = _grid_shape()
    shifted = Shape(shape.vertices + [0.0, 0.0, 1.0], shape.faces, name="grid2")
    pairs = np.array([[0, 143], [13, 50], [77, 77]])
    names = ["p", "q", "r"]
    sp, tp = write_pp_pair(tmp_path / "s.pp", tmp_path / "t.pp", pairs, names, shape, shifted)
    got, got_names, notes = read_pp_pair(sp, tp, shape, shifted)
    np.testing.assert_array_equal(got, pairs)
    assert got_names == names and notes == []


def test_two_points_on_one_vertex_is_an_error(tmp_path):
    shape = _grid_shape()
    write_pp(tmp_path / "s.pp", ["a", "b"], np.array([[1.0, 1.0, 0.0], [1.1, 1.0, 0.0]]))
    write_pp(tmp_path / "t.pp", ["a", "b"], np.array([[1.0, 1.0, 0.0], [4.0, 4.0, 0.0]]))
    with pytest.raises(LandmarkError, match="snap to the same source vertex"):
        read_pp_pair(tmp_path / "s.pp", tmp_path / "t.pp", shape, shape)


def test_write_pair_needs_unique_names(tmp_path):
    shape = _grid_shape()
    with pytest.raises(LandmarkError, match="unique"):
        write_pp_pair(tmp_path / "s.pp", tmp_path / "t.pp", np.array([[0, 0], [1, 1]]), ["a", "a"], shape, shape)
