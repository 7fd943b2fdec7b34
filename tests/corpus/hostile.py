"""Hostile-input cases of the corpus (issue 11): PLY header grammar, special files, size limits,
ground truth, sessions and autosaves that are damaged in one field each.

:func:`add_cases` writes the files beside the mirror-shape pair of ``make_corpus.build`` and
returns their :class:`Case` entries. Kinds added here (besides ``mesh-error``/``mesh-ok`` and
``landmark-error``/``landmark-ok``, run by the existing tests):

- ``gt-error``: ``corrkit match SOURCE TARGET --gt FILE`` exits 2, one line naming FILE;
- ``session-error`` / ``session-ok``: ``corrkit export FILE OUT`` exits 2 with one line / works;
- ``autosave-error``: the app's autosave reader keeps the file aside and reports the field.

``extra["env"]`` holds environment variables a case runs with (e.g. a lowered size limit).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import struct
from pathlib import Path

import numpy as np

DEEP = 100_000  # nesting depth far beyond Python's recursion limit


def _ply(V, F, fmt="binary_little_endian", vertex_props=("float x", "float y", "float z"), face_prop=None,
         extra_header=(), face_records=None) -> bytes:
    """A PLY file with a chosen header; the body follows the format (default: uchar/int triangles)."""
    face_prop = face_prop or "property list uchar int vertex_indices"
    head = ["ply", f"format {fmt} 1.0", *extra_header, f"element vertex {len(V)}",
            *(f"property {p}" for p in vertex_props), f"element face {len(F)}", face_prop, "end_header"]
    text = ("\n".join(head) + "\n").encode()
    if fmt == "ascii":
        rows = [" ".join(repr(float(x)) for x in v) for v in V] + ["3 " + " ".join(map(str, f)) for f in F]
        return text + ("\n".join(rows) + "\n").encode()
    order = "<" if fmt == "binary_little_endian" else ">"
    body = np.asarray(V, order + "f4").tobytes()
    if face_records is not None:
        return text + body + face_records
    rec = np.zeros(len(F), dtype=[("n", "u1"), ("i", order + "i4", 3)])
    rec["n"], rec["i"] = 3, F
    return text + body + rec.tobytes()


def _header_variant(good: bytes, old: bytes, new: bytes) -> bytes:
    head, sep, body = good.partition(b"end_header\n")
    assert old in head, old
    return head.replace(old, new, 1) + sep + body


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def session_document(out: Path, source: str, target: str, perm: np.ndarray, inv: np.ndarray) -> dict:
    """A valid session for the corpus pair (map = the true correspondence, two landmarks, a 4x4 C)."""
    entry = {}
    for side, name in (("source", source), ("target", target)):
        p = (out / name).resolve()
        entry[side] = {"path": str(p), "relative_path": name, "sha256": _sha(p), "size": p.stat().st_size,
                       "n_file_vertices": len(perm)}
    return {
        "format": "corrkit-session", "version": 1, "corrkit_version": "corpus", "saved_at": "2024-01-01T00:00:00",
        **entry, "keep_largest_component": False, "ground_truth": None,
        "landmarks": {"index_base": 0, "order": "mesh files' vertex order",
                      "pairs": [[0, int(inv[0])], [100, int(inv[100])]], "names": ["a", "b"]},
        "initialiser": {"name": "fmap", "params": {"k": 20}},
        "refiner": {"name": "zoomout", "params": {"k_max": 30, "k_step": 5}},
        "map": {"direction": "target -> source", "index_base": 0, "order": "one entry per target file vertex",
                "p2p": [int(x) for x in perm]},
        "fmap": {"shape": [4, 4], "C": np.eye(4).tolist(), "meaning": "rows = target basis, columns = source basis"},
        "metrics": [{"run": 1, "label": "zoomout", "step": 0, "k": 20, "k_N": 20, "k_M": 20, "seconds": 0.1,
                     "energy": 1.0, "coverage": 0.5, "smoothness": 1.2, "mean_error": None}],
    }


def add_cases(out: Path, Case, V, F, Vt, Ft, perm) -> list:
    """Write the hostile cases into ``out``; returns their :class:`Case` objects."""
    cases: list = []
    n = len(Vt)
    inv = np.argsort(perm)

    def put(name, data):
        (out / name).write_bytes(data if isinstance(data, bytes) else data.encode())

    def mesh_err(name, data, *expect, env=None):
        if data is not None:
            put(name, data)
        cases.append(Case(name, "mesh-error", tuple(expect), extra={"env": env} if env else {}))

    def mesh_ok(name, data, note=""):
        put(name, data)
        cases.append(Case(name, "mesh-ok", (), [int(x) for x in perm], note=note))

    # --- the PLY header grammar
    good = _ply(Vt, Ft)
    nan_count = struct.pack("<f", float("nan")) + np.asarray([0, 1, 2], "<i4").tobytes()
    mesh_err("ply_nan_list_count.ply", _ply(Vt, Ft, face_prop="property list float int vertex_indices",
                                            face_records=nan_count * len(Ft)),
             "list count type 'float', which is not an integer type")
    mesh_err("ply_count_nan.ply", _header_variant(good, f"element vertex {n}".encode(), b"element vertex nan"),
             "element 'vertex' has the count 'nan'")
    mesh_err("ply_count_float.ply", _header_variant(good, f"element face {len(Ft)}".encode(), b"element face 1.5"),
             "element 'face' has the count '1.5'")
    mesh_err("ply_count_negative.ply", _header_variant(good, f"element face {len(Ft)}".encode(),
                                                      b"element face -3"), "not a non-negative integer")
    mesh_err("ply_count_huge.ply", _header_variant(good, f"element face {len(Ft)}".encode(),
                                                  b"element face 999999999999"), "which need at least")
    mesh_err("ply_version.ply", _header_variant(good, b"format binary_little_endian 1.0",
                                                b"format binary_little_endian 2.0"), "only 1.0 exists")
    mesh_err("ply_bad_format.ply", _header_variant(good, b"format binary_little_endian 1.0",
                                                   b"format binary_middle_endian 1.0"), "is not 'format ascii")
    mesh_err("ply_no_format.ply", _header_variant(good, b"format binary_little_endian 1.0\n", b""),
             "declares an element before the 'format' line")
    mesh_err("ply_two_formats.ply", _header_variant(good, b"format binary_little_endian 1.0\n",
                                                    b"format binary_little_endian 1.0\nformat ascii 1.0\n"),
             "second 'format' line")
    mesh_err("ply_duplicate_element.ply", _header_variant(good, b"element face",
                                                          f"element vertex {n}\nproperty float q\nelement face"
                                                          .encode()), "declares the element 'vertex' twice")
    mesh_err("ply_duplicate_property.ply", _header_variant(good, b"property float z\n",
                                                           b"property float z\nproperty float x\n"),
             "declares the property 'x' twice")
    mesh_err("ply_unknown_type.ply", _header_variant(good, b"property float z", b"property float128 z"),
             "unknown type 'float128'")
    mesh_err("ply_short_list.ply", _header_variant(good, b"property list uchar int vertex_indices",
                                                   b"property list uchar vertex_indices"),
             "should be 'property list <count type> <value type> <name>'")
    mesh_err("ply_empty_element.ply", _header_variant(good, f"element vertex {n}".encode(),
                                                      f"element junk 3\nelement vertex {n}".encode()),
             "element 'junk' has no properties")
    mesh_err("ply_float_indices.ply", _header_variant(good, b"property list uchar int vertex_indices",
                                                      b"property list uchar float vertex_indices"),
             "vertex indices of type 'float'")
    mesh_err("ply_junk_line.ply", _header_variant(good, b"element face", b"hello world\nelement face"),
             "is not a PLY header line")
    mesh_err("ply_no_end_header.ply", good.split(b"end_header")[0], "no 'end_header' line")
    mesh_err("ply_list_in_vertex.ply", _header_variant(good, b"property float z\n",
                                                       b"property float z\nproperty list uchar int extra\n"),
             "vertex element has list properties")
    mesh_ok("ply_big_endian.ply", _ply(Vt, Ft, fmt="binary_big_endian"))
    crlf = _ply(Vt, Ft, fmt="ascii", extra_header=("comment made by hand", "obj_info a note")).replace(b"\n", b"\r\n")
    mesh_ok("ply_comments_crlf.ply", crlf, note="ASCII PLY with comment/obj_info lines and CRLF line ends")
    rec = np.zeros(len(Ft), dtype=[("n", "u1"), ("i", "<i4", 3), ("t", "u1"), ("uv", "<f4", 6), ("r", "u1")])
    rec["n"], rec["i"], rec["t"], rec["r"] = 3, Ft, 6, 200
    mesh_ok("ply_face_extras.ply", _ply(Vt, Ft, face_prop="property list uchar int vertex_indices\n"
                                        "property list uchar float texcoord\nproperty uchar red",
                                        face_records=rec.tobytes()),
            note="faces with a texture-coordinate list and a colour after the indices")

    # --- special files and size limits
    if hasattr(os, "mkfifo"):
        os.mkfifo(out / "fifo.off")
        mesh_err("fifo.off", None, "is a named pipe (FIFO), not a regular file")
    if os.path.exists("/dev/zero"):
        os.symlink("/dev/zero", out / "zero_link.ply")
        mesh_err("zero_link.ply", None, "is a character device, not a regular file")
    (out / "folder.off").mkdir()
    mesh_err("folder.off", None, "is a folder, not a file")
    padded = (out / "target.off").read_bytes() + b"# padding\n" * 20_000  # ~250 KB; the pair is ~52 KB each
    mesh_err("oversized.off", padded, "larger than the 100.0 KiB limit for meshes", "CORRKIT_MAX_MESH_BYTES",
             env={"CORRKIT_MAX_MESH_BYTES": "100K"})

    # --- landmarks: special files and the count limit
    good_lm = "".join(f"{i} {int(inv[i])}\n" for i in (0, 100, 200, 300, 400))
    if os.path.exists("/dev/zero"):
        os.symlink("/dev/zero", out / "lm_zero_link.txt")
        cases.append(Case("lm_zero_link.txt", "landmark-error", ("is a character device",)))
    if hasattr(os, "mkfifo"):
        os.mkfifo(out / "lm_fifo.txt")
        cases.append(Case("lm_fifo.txt", "landmark-error", ("is a named pipe (FIFO)",)))
    many = np.random.default_rng(3).choice(n, size=min(n, 600), replace=False)
    put("lm_too_many.txt", "".join(f"{i} {int(inv[i])}\n" for i in many))
    cases.append(Case("lm_too_many.txt", "landmark-error", ("more than 500 landmarks", "CORRKIT_MAX_LANDMARKS"),
                      extra={"env": {"CORRKIT_MAX_LANDMARKS": "500"}}))
    put("lm_at_limit.txt", good_lm)
    cases.append(Case("lm_at_limit.txt", "landmark-ok", extra={"env": {"CORRKIT_MAX_LANDMARKS": "5"}}))
    put("lm_over_limit.txt", good_lm + f"7 {int(inv[7])}\n")
    cases.append(Case("lm_over_limit.txt", "landmark-error", ("has more than 5 landmarks; corrkit uses at most 5",),
                      extra={"env": {"CORRKIT_MAX_LANDMARKS": "5"}}))

    # --- ground truth (map files) with an index-base header and other corners
    def gt_err(name, data, *expect, env=None):
        if data is not None:
            put(name, data)
        cases.append(Case(name, "gt-error", tuple(expect), extra={"env": env} if env else {}))

    lines = "".join(f"{int(x)}\n" for x in perm)
    gt_err("gt_base_word.txt", "# index-base: one\n" + lines, "declares index-base 'one'; it must be 0 or 1")
    gt_err("gt_base_missing.txt", "# index-base:\n" + lines, "declares index-base '(nothing)'")
    gt_err("gt_base_two.txt", "# index-base: 2\n" + lines, "declares index-base '2'")
    gt_err("gt_base_one_but_zero.txt", "# index-base: 1\n" + lines, "has indices outside")
    gt_err("gt_huge_integer.txt", lines.replace("\n", "\n123456789012345678901234567890\n", 1),
           "too large to be a vertex index")
    gt_err("gt_float.txt", lines.replace("\n", ".5\n", 1), "line 1 is not an integer index")
    gt_err("gt_short.txt", "".join(f"{int(x)}\n" for x in perm[:-1]), f"has {n - 1} entries but the target mesh")
    buf = _npy_bytes(perm.astype(np.float64) + 0.25)
    gt_err("gt_fractional.npy", buf, "fractional, NaN or infinite values where vertex indices belong")
    gt_err("gt_2d.npy", _npy_bytes(np.stack([perm, perm], 1)), "not a list of indices")
    gt_err("gt_strings.npy", _npy_bytes(np.array(["a"] * n)), "not integer vertex indices")
    gt_err("gt_garbage.npy", b"\x93NUMPY garbage", "cannot read .npy map")
    gt_err("gt_binary.txt", b"\xff\xfe\x00\x01" * 10, "not UTF-8 text")
    if os.path.exists("/dev/zero"):
        os.symlink("/dev/zero", out / "gt_zero_link.txt")
        gt_err("gt_zero_link.txt", None, "is a character device")
    gt_err("gt_too_big.txt", lines, "larger than the 1.0 KiB limit", env={"CORRKIT_MAX_FILE_BYTES": "1K"})
    # (the meshes are not "files" but "meshes": their own limit, CORRKIT_MAX_MESH_BYTES, applies)

    # --- sessions, each damaged in one field
    base = session_document(out, "source.off", "target.off", perm, inv)

    def session(name, doc=None, text=None, kind="session-error", expect=()):
        if text is None:
            text = json.dumps(doc)
        put(name, text)
        cases.append(Case(name, kind, tuple(expect)))

    def variant(change):
        doc = copy.deepcopy(base)
        change(doc)
        return doc

    session("session_good.json", base, kind="session-ok")
    session("session_version_string.json", variant(lambda d: d.update(version="1")),
            expect=("version is a string, not an integer",))
    session("session_version_newer.json", variant(lambda d: d.update(version=99)),
            expect=("written by a newer corrkit (session version 99)",))
    session("session_source_string.json", variant(lambda d: d.update(source="source.off")),
            expect=("source is a string, not an object",))
    session("session_null.json", text="null", expect=("JSON null",))
    session("session_deep.json", text='{"format": "corrkit-session", "version": 1, "metrics": '
            + "[" * DEEP + "]" * DEEP + "}", expect=("nested too deeply",))
    session("session_huge_int.json", variant(lambda d: d["map"]["p2p"].__setitem__(0, 10**30)),
            expect=("map.p2p holds an integer too large to be an index",))
    session("session_huge_digits.json",
            text=json.dumps(base).replace('"index_base": 0, "order": "one', '"index_base": ' + "9" * 5000
                                          + ', "order": "one'),
            expect=("holds a value that cannot be read",))
    session("session_float_index.json", variant(lambda d: d["map"]["p2p"].__setitem__(3, 3.0)),
            expect=("map.p2p[3] holds a number where an integer index belongs",))
    session("session_float_landmark.json", variant(lambda d: d["landmarks"].update(pairs=[[1.5, 2]])),
            expect=("landmarks.pairs[0] holds a number where an integer index belongs",))
    session("session_landmark_3_columns.json", variant(lambda d: d["landmarks"].update(pairs=[[1, 2, 3], [4, 5, 6]])),
            expect=("landmarks.pairs[0] has 3 numbers, expected 2",))
    session("session_landmark_out_of_range.json", variant(lambda d: d["landmarks"].update(pairs=[[0, n + 5], [1, 2]])),
            expect=(f"target vertex {n + 5}, but the target mesh has only",))
    session("session_nan_fmap.json", text=json.dumps(variant(lambda d: d["fmap"]["C"][1].__setitem__(2, float("nan")))),
            expect=("fmap.C holds NaN or infinite values",))
    session("session_fmap_shape.json", variant(lambda d: d["fmap"].update(shape=[10**6, 10**6])),
            expect=("fmap.shape is",))
    session("session_index_base.json", variant(lambda d: d["map"].update(index_base=7)),
            expect=("map.index_base is 7, outside [0, 1]",))
    session("session_map_out_of_range.json", variant(lambda d: d["map"]["p2p"].__setitem__(0, 10**6)),
            expect=("its map does not fit the meshes",))
    session("session_metrics_row_list.json", variant(lambda d: d.update(metrics=[[1, 2]])),
            expect=("metrics[0] is a list, not an object",))
    session("session_params_nested.json", variant(lambda d: d["initialiser"].update(params={"k": [20]})),
            expect=("initialiser.params.k is a list, not a single value",))
    session("session_names_not_strings.json", variant(lambda d: d["landmarks"].update(names=[1, 2])),
            expect=("landmarks.names[0] is an integer, not a string",))
    session("session_empty.json", text="", expect=("is not valid JSON",))
    session("session_mesh_changed.json", variant(lambda d: d["source"].update(sha256="0" * 64)),
            expect=("changed since the session was saved",))

    # --- autosaves of the app, each damaged in one field
    auto = {"version": 1, "source": str((out / "source.off").resolve()), "target": str((out / "target.off").resolve()),
            "n_source_file_vertices": n, "n_target_file_vertices": n,
            "landmarks": [{"source": 0, "target": int(inv[0]), "name": "a", "uid": 1}], "saved_landmarks": [],
            "dirty": True, "landmark_path": None,
            "view": {"cameras": [{"R": np.eye(3).tolist(), "offset": [0, 0, 0], "distance": 3.0}] * 2,
                     "linked": True, "wireframe": False, "shaded": True, "color_mode": "correspondence",
                     "landmark_mode": False}, "saved_at": "2024-01-01 00:00:00"}

    def autosave(name, change=None, text=None, expect=()):
        doc = copy.deepcopy(auto)
        if change is not None:
            change(doc)
        put(name, text if text is not None else json.dumps(doc))
        cases.append(Case(name, "autosave-error", tuple(expect)))

    put("autosave_good.json", json.dumps(auto))
    autosave("autosave_view_list.json", lambda d: d.update(view=[1, 2]), expect=("view is a list, not an object",))
    autosave("autosave_landmark_inf.json", lambda d: d["landmarks"][0].update(source=float("inf")),
             expect=("landmarks[0].source is a number, not an integer",))
    autosave("autosave_null.json", text="null", expect=("the document is null, not an object",))
    autosave("autosave_deep.json", text="[" * DEEP + "]" * DEEP, expect=("nested too deeply",))
    autosave("autosave_camera_nan.json", lambda d: d["view"]["cameras"][0]["R"][0].__setitem__(0, float("nan")),
             expect=("view.cameras[0].R holds NaN or infinite values",))
    autosave("autosave_version_string.json", lambda d: d.update(version="1"), expect=("version is a string",))
    autosave("autosave_uid_float.json", lambda d: d["landmarks"][0].update(uid=1.5),
             expect=("landmarks[0].uid is a number, not an integer",))
    autosave("autosave_not_json.json", text="{broken", expect=("is not valid JSON",))
    return cases


def _npy_bytes(arr: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()
