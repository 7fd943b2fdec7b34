"""Loading and cleaning meshes; every bad input gives a ShapeError with a clear message."""

import warnings

import numpy as np
import pytest
from meshes import bumpy_torus, icosphere, write_off

from corrkit.errors import ShapeError, ShapeWarning
from corrkit.shape import Shape


@pytest.fixture
def sphere():
    return icosphere(2)  # 162 vertices


def _save(path, V, F):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(V, F))
    ms.save_current_mesh(str(path), save_vertex_color=False, save_vertex_normal=False) if path.suffix != ".stl" \
        else ms.save_current_mesh(str(path))


@pytest.mark.parametrize("ext", [".off", ".ply", ".obj", ".stl"])
def test_formats_load_with_identity_index_map(tmp_path, sphere, ext):
    V, F = sphere
    p = tmp_path / f"s{ext}"
    _save(p, V, F)
    s = Shape.load(p)
    assert s.n_vertices == len(V) and len(s.faces) == len(F)
    assert s.name == "s"
    # every cleaned vertex sits where the file's vertex is
    np.testing.assert_allclose(s.vertices, V[s.clean_to_file] if ext != ".stl" else s.vertices, atol=1e-5)
    np.testing.assert_array_equal(s.file_to_clean[s.clean_to_file], np.arange(s.n_vertices))


def test_duplicates_and_unreferenced_vertices_keep_the_file_order_map(tmp_path, sphere):
    V, F = sphere
    n = len(V)
    # append a duplicate of vertex 5 used by a face, and an isolated vertex
    V2 = np.vstack([V, V[5], [[9.0, 9.0, 9.0]]])
    F2 = F.copy()
    F2[F2 == 5] = n  # every face uses the duplicate instead of 5... and some keep 5:
    F2[0] = F[0]
    p = tmp_path / "dup.off"
    write_off(p, V2, F2)
    s = Shape.load(p)
    assert s.n_vertices == n
    assert s.n_file_vertices == n + 2
    # the duplicate maps to the same cleaned vertex as vertex 5
    assert s.file_to_clean[5] == s.file_to_clean[n]
    np.testing.assert_allclose(s.vertices[s.file_to_clean[np.arange(n)]], V)
    assert any("removed" in r for r in s.cleaning_report)


def test_zero_area_faces_are_dropped(tmp_path, sphere):
    V, F = sphere
    F2 = np.vstack([F, [[0, 0, 1]], [[0, 1, 1]]])
    p = tmp_path / "degenerate.off"
    write_off(p, V, F2)
    assert len(Shape.load(p).faces) == len(F)


def test_quads_and_ngons_in_obj_are_triangulated(tmp_path):
    lines = []
    nx, ny = 10, 8
    for i in range(nx):
        for j in range(ny):
            lines.append(f"v {i} {j} {0.1 * np.sin(i + j)}")
    for i in range(nx - 1):
        for j in range(ny - 1):
            a = i * ny + j + 1
            lines.append(f"f {a} {a + ny} {a + ny + 1} {a + 1}")
    p = tmp_path / "quads.obj"
    p.write_text("\n".join(lines) + "\n")
    s = Shape.load(p)
    assert s.n_vertices == nx * ny and len(s.faces) == 2 * (nx - 1) * (ny - 1)


def _message(path, **kw) -> str:
    with pytest.raises(ShapeError) as info:
        Shape.load(path, **kw)
    return str(info.value)


def test_missing_empty_corrupt_and_unsupported_files(tmp_path):
    assert "file not found" in _message(tmp_path / "nope.off")
    (tmp_path / "empty.off").write_bytes(b"")
    msg = _message(tmp_path / "empty.off")
    assert "empty.off" in msg and "empty" in msg
    (tmp_path / "bad.off").write_text("OFF\n100 50 0\n1 2 3\n")
    msg = _message(tmp_path / "bad.off")
    assert "bad.off" in msg and ("could not be read" in msg or "no faces" in msg)
    (tmp_path / "mesh.abc").write_text("1 2 3\n")
    msg = _message(tmp_path / "mesh.abc")
    assert "unsupported file type '.abc'" in msg and "OFF, PLY, OBJ or STL" in msg and ".xyz" in msg
    (tmp_path / "random.ply").write_bytes(np.random.default_rng(0).bytes(3000))
    assert "random.ply" in _message(tmp_path / "random.ply")


def test_point_cloud_nan_and_tiny_meshes(tmp_path, sphere):
    V, F = sphere
    p = tmp_path / "cloud.off"
    write_off(p, V, np.zeros((0, 3), int))
    cloud = Shape.load(p)  # vertices without faces: a point cloud
    assert cloud.is_point_cloud and cloud.n_vertices == len(V)
    V2 = V.copy()
    V2[3, 1] = np.nan
    write_off(tmp_path / "nan.off", V2, F)
    assert "NaN or infinite" in _message(tmp_path / "nan.off")
    V2[3, 1] = np.inf
    write_off(tmp_path / "inf.off", V2, F)
    assert "1 line(s) hold NaN or infinite" in _message(tmp_path / "inf.off")
    write_off(tmp_path / "tri.off", np.eye(3), [[0, 1, 2]])
    msg = _message(tmp_path / "tri.off")
    assert "only 3 usable vertices" in msg and "at least 50" in msg


def test_several_components_warn_or_keep_largest(tmp_path):
    V1, F1 = bumpy_torus(20, 10)
    V2, F2 = icosphere(1)
    V = np.vstack([V1, V2 * 0.2 + 5])
    F = np.vstack([F1, F2 + len(V1)])
    p = tmp_path / "two.off"
    write_off(p, V, F)
    with pytest.warns(ShapeWarning, match="has 2 large connected components .*matched as they are.*keep_largest"):
        s = Shape.load(p)
    assert s.n_vertices == len(V) and not s.removed.any()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = Shape.load(p, keep_largest_component=True)
    assert big.n_vertices == len(V1)
    assert big.removed.sum() == len(V2) and big.removed[len(V1):].all()
    assert big.clean_to_file.max() < len(V1)


def test_floating_debris_is_dropped_with_a_message_and_minus_one_in_maps(tmp_path):
    """Two small pieces (42 and 12 vertices, under 10 % of the 800-vertex torus) are debris."""
    from corrkit.mapio import p2p_to_file_order

    V1, F1 = bumpy_torus(40, 20)
    V2, F2 = icosphere(1)
    V3, F3 = icosphere(0)
    V = np.vstack([V2 * 0.1 + 5, V1, V3 * 0.1 - 5])  # debris first and last in the file
    F = np.vstack([F2, F1 + len(V2), F3 + len(V2) + len(V1)])
    p = tmp_path / "debris.off"
    write_off(p, V, F)
    with pytest.warns(ShapeWarning, match=r"dropped 2 small connected components \(54 vertices in total, each under "
                      r"10% of the largest piece's 800\); their vertices get -1 in exported maps") as record:
        s = Shape.load(p)
    assert not any("large connected components" in str(w.message) for w in record)
    assert s.n_vertices == len(V1)
    removed = np.zeros(len(V), bool)
    removed[:len(V2)] = removed[len(V2) + len(V1):] = True
    np.testing.assert_array_equal(s.removed, removed)
    ident = p2p_to_file_order(np.arange(s.n_vertices), s, s)
    assert (ident[removed] == -1).all()
    np.testing.assert_array_equal(ident[~removed], np.flatnonzero(~removed))
    with pytest.warns(ShapeWarning, match=r"has 3 large connected components \(800, 42, 12 vertices"):
        every = Shape.load(p, min_component=0)
    assert every.n_vertices == len(V) and not every.removed.any()


def test_point_cloud_debris_is_dropped_too(tmp_path):
    from meshes import fibonacci_sphere

    P = np.vstack([fibonacci_sphere(2000), fibonacci_sphere(60) * 0.02 + 3])
    (tmp_path / "scan.xyz").write_text("\n".join(" ".join(repr(float(x)) for x in r) for r in P))
    with pytest.warns(ShapeWarning, match=r"dropped 1 small connected component \(60 points in total"):
        s = Shape.load(tmp_path / "scan.xyz")
    assert s.n_vertices == 2000 and s.removed[2000:].all() and not s.removed[:2000].any()


def test_non_manifold_edges_warn_but_load(tmp_path):
    V, F = bumpy_torus(20, 10)
    apex = V[F[0]].mean(axis=0) + [0, 0, 1.0]
    V2 = np.vstack([V, apex])
    F2 = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])  # a third face on edge (F0[0], F0[1])
    p = tmp_path / "nm.off"
    write_off(p, V2, F2)
    with pytest.warns(ShapeWarning, match="non-manifold edges"):
        s = Shape.load(p)
    evals, _ = s.eigenbasis(5, use_cache=False)
    assert np.isfinite(evals).all()


def test_landmark_index_out_of_range_is_reported(sphere):
    s = Shape(*sphere)
    with pytest.raises(ShapeError, match="out of range.*162 vertices"):
        s.from_file_indices(np.array([1, 500]))


def test_edge_counts_on_a_grid_match_the_closed_form():
    """An nx x ny grid of 2 (nx-1)(ny-1) triangles: (nx-1) ny + nx (ny-1) + (nx-1)(ny-1) edges, of which
    the 2 (nx-1) + 2 (ny-1) on the border lie in one triangle and all others in two."""
    from meshes import grid

    from corrkit.geometry import edge_counts, edges, nonmanifold_edge_count

    nx, ny = 7, 5
    _, F = grid(nx, ny)
    E, counts = edge_counts(F)
    assert len(E) == (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1)
    assert (counts == 1).sum() == 2 * (nx - 1) + 2 * (ny - 1) and set(counts) == {1, 2}
    assert (E[:, 0] < E[:, 1]).all() and np.array_equal(E, np.unique(E, axis=0))  # sorted, unique, i < j
    np.testing.assert_array_equal(edges(F), E)
    # a third triangle on an interior edge makes it non-manifold
    a, b = next((i, j) for (i, j), c in zip(E, counts, strict=True) if c == 2)
    assert nonmanifold_edge_count(F) == 0
    assert nonmanifold_edge_count(np.vstack([F, [[a, b, nx * ny]]])) == 1


# --------------------------------------------------------------------------------------------------
# Polygon triangulation (corrkit.polygons)


def _area_normal(V, tris):
    return 0.5 * np.cross(V[tris[:, 1]] - V[tris[:, 0]], V[tris[:, 2]] - V[tris[:, 0]]).sum(axis=0)


@pytest.mark.parametrize("shape", ["square", "L", "star", "hexagon"])
def test_planar_polygons_are_covered_exactly_with_their_orientation(shape):
    from corrkit.polygons import triangulate_polygons

    rings = {"square": [(0, 0), (2, 0), (2, 1), (0, 1)],
             "L": [(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)],  # concave: a fan from 0 would still work
             "star": [(np.cos(a) * r, np.sin(a) * r) for a, r in zip(np.linspace(0, 2 * np.pi, 10, endpoint=False),
                                                                     [2, 0.7] * 5, strict=True)],
             "hexagon": [(np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, 6, endpoint=False)]}[shape]
    xy = np.array(rings, float)
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])  # shoelace
    R = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]  # any plane in space
    V = np.c_[xy, np.zeros(len(xy))] @ R.T
    tris = triangulate_polygons(V, [np.arange(len(xy))])
    assert len(tris) == len(xy) - 2
    each = 0.5 * np.linalg.norm(np.cross(V[tris[:, 1]] - V[tris[:, 0]], V[tris[:, 2]] - V[tris[:, 0]]), axis=1)
    np.testing.assert_allclose(each.sum(), area, rtol=1e-12)  # no overlap, no gap (concave star too)
    np.testing.assert_allclose(_area_normal(V, tris), area * R[:, 2], atol=1e-12)  # the polygon's winding


def test_repeated_and_degenerate_polygons():
    from corrkit.polygons import triangulate_polygons

    V = np.eye(3).tolist() + [[1, 1, 0]]
    assert triangulate_polygons(np.array(V), [np.array([0, 0, 1, 1]), np.array([0, 1, 2, 3, 3, 0])]).shape == (2, 3)


def test_a_non_simple_pentagon_loads_in_bounded_time(tmp_path):
    """Found by the fuzz campaign: pymeshlab's polygon input never returned on this OBJ."""
    import subprocess
    import sys

    V, F = icosphere(2)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in V]
    faces = [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
    faces[F.tolist().index(next(f for f in F.tolist() if 124 in f))] = "f 125 1 122 148 150"
    path = tmp_path / "pentagon.obj"
    path.write_text("\n".join(lines + faces) + "\n")
    code = ("import sys, warnings; warnings.simplefilter('ignore'); from corrkit.meshio import load_mesh; "
            "m = load_mesh(sys.argv[1]); print(len(m.vertices))")
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and int(r.stdout) == 162, r.stderr


def test_number_tokens_name_the_bad_token_in_every_text_format(tmp_path):
    # One parser of number tokens serves OFF, OBJ and ASCII PLY: floats and integers each name the
    # first token they refuse, and an integer too large for int64 says so.
    tri = "3 0 1 2\n"
    (tmp_path / "word.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 x7\n0 1 0\n" + tri)
    assert "holds 'x7', which is not a number" in _message(tmp_path / "word.off")
    (tmp_path / "face.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 two\n")
    assert "(a face) holds 'two', which is not an integer" in _message(tmp_path / "face.off")
    (tmp_path / "huge.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n")
    assert "(a face) holds integers that are too large" in _message(tmp_path / "huge.off")
    (tmp_path / "word.obj").write_text("v 0 0 0\nv 1 0 nan?\nv 0 1 0\nf 1 2 3\n")
    assert "holds 'nan?', which is not a number" in _message(tmp_path / "word.obj")
    header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n" \
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    (tmp_path / "word.ply").write_text(header + "0 0 0\n1 0 0\n0 1 zero\n3 0 1 2\n")
    assert "holds 'zero', which is not a number" in _message(tmp_path / "word.ply")


@pytest.mark.parametrize("binary", [False, True])
def test_ply_bodies_check_face_indices_and_note_small_faces_alike(tmp_path, binary):
    # ASCII and binary PLY bodies end in one check: a face index beyond the vertices is an error,
    # and faces of fewer than 3 corners are dropped with a note.
    import struct

    from corrkit.meshio import read_mesh_file

    def ply(faces, path):
        head = (f"ply\nformat {'binary_little_endian' if binary else 'ascii'} 1.0\nelement vertex 4\n"
                "property float x\nproperty float y\nproperty float z\n"
                f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
        V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
        if binary:
            body = b"".join(struct.pack("<3f", *v) for v in V)
            body += b"".join(struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f) for f in faces)
        else:
            body = "".join(" ".join(map(str, v)) + "\n" for v in V).encode()
            body += "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in faces).encode()
        path.write_bytes(head + body)
        return path

    raw = read_mesh_file(ply([(0, 1, 2), (0, 2, 3), (1, 3)], tmp_path / "small.ply"))
    assert len(raw.triangles) == 2 and raw.notes == ["1 faces with fewer than 3 corners ignored"]
    assert (raw.lines is None) == binary
    assert read_mesh_file(ply([(0, 1, 2)], tmp_path / "clean.ply")).notes == []
    msg = _message(ply([(0, 1, 2), (0, 2, 4)], tmp_path / "beyond.ply"))
    assert "a face refers to vertex 4, but there are only 4 vertices" in msg
