"""Reading and cleaning meshes, with an index map back to the file's own vertex order.

The four formats (OFF, PLY, OBJ, STL) are parsed here, in numpy, and every count and index is
checked against the data before anything is allocated: pymeshlab's readers crash the process
(segmentation fault) on face indices out of range, on polygons listing fewer corners than they
declare and on OBJ index 0, hang on binary STL files with a wrong triangle count, and silently drop
vertices with NaN coordinates. Polygons are triangulated by :mod:`corrkit.polygons` (pymeshlab's
polygon input hangs on some non-simple polygons); pymeshlab then cleans the checked arrays (merges
duplicate vertices, drops duplicate and zero-area faces and unreferenced vertices). Finally faces
are oriented coherently (closed components outward).

Vertex order of a file: the order of its vertex records (OFF, PLY, OBJ). STL has no shared
vertices; its vertices are the distinct corner positions in order of first appearance.
"""

from __future__ import annotations

import os
import re
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ShapeError, ShapeWarning

SUPPORTED_EXTENSIONS = (".off", ".ply", ".obj", ".stl")
MIN_VERTICES = 50
#: Coordinates beyond this magnitude overflow areas and cotangents (squared twice).
MAX_COORDINATE = 1e75

_REEXPORT = "Re-export the mesh from your modelling tool (e.g. MeshLab: File > Export Mesh)."


@dataclass
class CleanedMesh:
    """A cleaned triangle mesh and how its vertices relate to the file's vertices.

    ``clean_to_file[i]`` is the file's 0-based index of cleaned vertex ``i``; ``file_to_clean[j]`` is
    the cleaned vertex standing for file vertex ``j`` (itself, the survivor of a merged duplicate, or
    for a vertex that cleaning dropped, the nearest cleaned vertex); ``dropped[j]`` is True for the
    latter kind. ``report`` lists what cleaning did, in words. ``removed[j]`` is True for the file
    vertices of dropped connected components (they get ``-1`` in exported maps); ``normals`` are the
    file's per-vertex normals of a point cloud (cleaned order), if it has them.
    """

    vertices: np.ndarray
    faces: np.ndarray
    clean_to_file: np.ndarray
    file_to_clean: np.ndarray
    dropped: np.ndarray
    report: list[str]
    removed: np.ndarray | None = None
    normals: np.ndarray | None = None


@dataclass
class RawMesh:
    """A mesh as read from a file, before cleaning: vertices in file order and polygons.

    ``triangles`` is ``(t, 3)`` int64; ``polygons`` holds the faces with more than three corners;
    ``lines`` is, per vertex, the 1-based line of the file it came from (text formats; else None).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    polygons: list[np.ndarray] = field(default_factory=list)
    lines: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    normals: np.ndarray | None = None  # per-vertex ``nx ny nz`` of a PLY, when it has them

    @property
    def n_faces(self) -> int:
        """Number of faces (triangles and polygons)."""
        return len(self.triangles) + len(self.polygons)


class _Bad(Exception):
    """A parse problem, turned into a :class:`ShapeError` with the file's name by the caller."""

    def __init__(self, detail: str, fix: str = _REEXPORT):
        super().__init__(detail)
        self.detail, self.fix = detail, fix


# --------------------------------------------------------------------------------------------------
# Format sniffing


def sniff_format(data: bytes) -> str | None:
    """The mesh format the bytes look like (``"off"``, ``"ply"``, ``"obj"``, ``"stl"``) or None."""
    head = data[:1024].lstrip()
    if head[:3].lower() == b"ply" and head[3:4] in (b"\n", b"\r"):
        return "ply"
    if re.match(rb"(ST)?C?N?4?n?OFF\b", head):
        return "off"
    if len(data) >= 84 and 84 + 50 * struct.unpack_from("<I", data, 80)[0] == len(data):
        return "stl"
    if head[:5].lower() == b"solid" and b"facet" in data[:4096].lower():
        return "stl"
    if re.search(rb"(?m)^\s*v\s+[-+.\d]", data[:8192]) and re.search(rb"(?m)^\s*f\s", data):
        return "obj"
    return None


# --------------------------------------------------------------------------------------------------
# Text helpers


def _text_lines(data: bytes) -> list[bytes]:
    """Lines of a text file (LF or CRLF), comments after ``#`` removed (bytes, so no Unicode quirks)."""
    if b"\0" in data:
        raise _Bad("it contains NUL bytes, so it is not a text file (binary data or a damaged copy)")
    lines = data.split(b"\n")
    if b"#" in data:
        lines = [ln.split(b"#", 1)[0] for ln in lines]
    return lines


def _floats(tokens: list[bytes], what: str) -> np.ndarray:
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        for t in tokens:
            try:
                float(t)
            except ValueError:
                raise _Bad(f"{what} holds {t[:30].decode('latin-1')!r}, which is not a number") from None
        raise _Bad(f"{what} holds values that are not numbers") from None


def _ints(tokens: list[bytes], what: str) -> np.ndarray:
    try:
        return np.array(tokens, dtype=np.int64)
    except (ValueError, OverflowError):
        for t in tokens:
            try:
                int(t)
            except ValueError:
                raise _Bad(f"{what} holds {t[:30].decode('latin-1')!r}, which is not an integer") from None
        raise _Bad(f"{what} holds integers that are too large") from None


def _split_polygons(faces: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray], int]:
    """Triangles, larger polygons and the count of faces with fewer than 3 corners (dropped)."""
    tris, polys, small = [], [], 0
    for f in faces:
        if len(f) == 3:
            tris.append(f)
        elif len(f) > 3:
            polys.append(f)
        else:
            small += 1
    T = np.array(tris, dtype=np.int64).reshape(-1, 3)
    return T, polys, small


def _check_indices(idx: np.ndarray, n: int, where) -> None:
    bad = (idx < 0) | (idx >= n)
    if bad.any():
        i = int(np.flatnonzero(bad.ravel())[0])
        raise _Bad(
            f"{where(i)} refers to vertex {int(idx.ravel()[i])}, but there are only {n} vertices "
            f"(valid indices 0 to {n - 1})"
        )


# --------------------------------------------------------------------------------------------------
# OFF


def _off_fast(data: bytes) -> RawMesh | None:
    """Plain triangle OFF without comments, parsed in one pass; None means: use the careful parser."""
    if b"#" in data or b"\0" in data:
        return None
    head = data.split(None, 4)
    if len(head) < 5 or head[0] not in (b"OFF", b"NOFF", b"COFF", b"CNOFF"):
        return None
    try:
        nv, nf, _ = int(head[1]), int(head[2]), int(head[3])
    except ValueError:
        return None
    tokens = head[4].split()
    if nv <= 0 or nf < 0 or len(tokens) < 3 * nv + 4 * nf or (len(tokens) - 4 * nf) % nv:
        return None
    cols = (len(tokens) - 4 * nf) // nv  # 3, or 6/7 with normals or colours (NOFF, COFF)
    if nf and not (np.array(tokens[cols * nv :: 4], dtype="S") == b"3").all():
        return None
    try:
        V = np.array(tokens[: cols * nv], dtype=np.float64).reshape(nv, cols)[:, :3]
        F = np.array(tokens[cols * nv :], dtype=np.int64).reshape(nf, 4)[:, 1:]
    except (ValueError, OverflowError):
        return None
    if not np.isfinite(V).all() or (len(F) and (F.min() < 0 or F.max() >= nv)):
        return None  # the careful parser names the lines
    return RawMesh(np.ascontiguousarray(V), np.ascontiguousarray(F))


def _read_off(data: bytes) -> RawMesh:
    fast = _off_fast(data)
    if fast is not None:
        return fast
    first = data.lstrip().split(b"\n", 1)[0].split()
    if len(first) > 1 and first[0].endswith(b"OFF") and first[1].upper() == b"BINARY":
        raise _Bad("binary OFF is not supported", "Export the mesh as ASCII OFF, PLY or OBJ.")
    lines = _text_lines(data)
    pos = 0
    while pos < len(lines) and not lines[pos].strip():
        pos += 1
    if pos == len(lines):
        raise _Bad("it holds only comments or blank lines")
    head = lines[pos].split()
    m = re.fullmatch(rb"(ST)?(C)?(N)?(4)?(n)?OFF", head[0])
    if not m:
        raise _Bad(f"it does not start with an OFF header (found {head[0][:20].decode('latin-1')!r})")
    if m.group(4) or m.group(5):
        raise _Bad("4D/nD OFF files are not supported", "Export a 3D OFF, PLY or OBJ mesh.")
    if len(head) > 1 and head[1].upper() == b"BINARY":
        raise _Bad("binary OFF is not supported", "Export the mesh as ASCII OFF, PLY or OBJ.")
    counts = head[1:]
    pos += 1
    while len(counts) < 2:
        while pos < len(lines) and not lines[pos].strip():
            pos += 1
        if pos == len(lines):
            raise _Bad("the header has no vertex and face counts (the file is truncated?)")
        counts += lines[pos].split()
        pos += 1
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except ValueError:
        shown = b" ".join(counts[:3]).decode("latin-1")[:40]
        raise _Bad(f"the counts line {shown!r} is not 'vertices faces edges' integers") from None
    if nv < 0 or nf < 0:
        raise _Bad(f"the header declares negative counts ({nv} vertices, {nf} faces)")
    body = [(i, ln) for i, ln in enumerate(lines[pos:], start=pos + 1) if ln.strip()]
    if nv + nf > len(body):
        raise _Bad(
            f"the header declares {nv} vertices and {nf} faces, but only {len(body)} data line(s) follow "
            "(the file is truncated, or the counts are wrong)"
        )
    vlines = body[:nv]
    vrows = [ln.split() for _, ln in vlines]
    for (lineno, _), t in zip(vlines, vrows, strict=True):
        if len(t) < 3:
            raise _Bad(f"line {lineno} should be a vertex 'x y z' but has {len(t)} value(s)")
    V = _floats([x for t in vrows for x in t[:3]], "a vertex line").reshape(nv, 3)
    flines = body[nv : nv + nf]
    frows = [ln.split() for _, ln in flines]
    fast = None
    if all(len(t) == 4 and t[0] == b"3" for t in frows):
        try:
            fast = np.array([x for t in frows for x in t[1:]], dtype=np.int64).reshape(nf, 3)
        except (ValueError, OverflowError):
            fast = None
    if fast is not None:
        _check_indices(fast, nv, lambda i: f"line {flines[i // 3][0]} (a face)")
        return RawMesh(V, fast, [], np.array([i for i, _ in vlines]))
    faces = []
    for (lineno, _), t in zip(flines, frows, strict=True):
        try:
            k = int(t[0])
        except ValueError:
            raise _Bad(f"line {lineno} should be a face 'k i1 ... ik' but starts with "
                       f"{t[0][:20].decode('latin-1')!r}") from None
        if k < 0 or k > len(t) - 1:
            raise _Bad(f"line {lineno} declares a face of {k} corners but lists {len(t) - 1} value(s)")
        f = _ints(t[1 : k + 1], f"line {lineno} (a face)")
        _check_indices(f, nv, lambda i, lineno=lineno: f"line {lineno} (a face)")
        faces.append(f)
    T, polys, small = _split_polygons(faces)
    notes = [f"{small} faces with fewer than 3 corners ignored"] if small else []
    return RawMesh(V, T, polys, np.array([i for i, _ in vlines]), notes)


# --------------------------------------------------------------------------------------------------
# OBJ


def _obj_fast(data: bytes) -> RawMesh | None:
    """Triangle OBJ with positive indices, parsed in bulk; None means: use the careful parser."""
    if b"\0" in data or b"\t" in data:
        return None
    lines = data.split(b"\n")
    vl = b" ".join(ln for ln in lines if ln[:2] == b"v ")
    fl = b" ".join(ln for ln in lines if ln[:2] == b"f ")
    vt, ft = vl.split(), (re.sub(rb"/\S*", b"", fl) if b"/" in fl else fl).split()
    nv, nf = len(vt) // 4, len(ft) // 4
    if nv == 0 or len(vt) != 4 * nv or len(ft) != 4 * nf:
        return None
    if vl.count(b"v ") < nv or not (np.array(vt[::4], dtype="S") == b"v").all():
        return None
    if nf and not (np.array(ft[::4], dtype="S") == b"f").all():
        return None
    try:
        V = np.array(vt, dtype="S").reshape(nv, 4)[:, 1:].astype(np.float64)
        F = np.array(ft, dtype="S").reshape(nf, 4)[:, 1:].astype(np.int64) - 1
    except (ValueError, OverflowError):
        return None
    if not np.isfinite(V).all() or (nf and (F.min() < 0 or F.max() >= nv)):
        return None
    return RawMesh(V, F)


def _read_obj(data: bytes) -> RawMesh:
    fast = _obj_fast(data)
    if fast is not None:
        return fast
    lines = _text_lines(data)
    vrows, vlines, frows, flines, fcount_v = [], [], [], [], []
    for lineno, ln in enumerate(lines, start=1):
        s = ln.lstrip()
        if s[:2] == b"v " or s[:2] == b"v\t":
            t = s.split()
            if len(t) < 4:
                raise _Bad(f"line {lineno} should be a vertex 'v x y z' but has {len(t) - 1} value(s)")
            vrows.append(t[1:4])
            vlines.append(lineno)
        elif s[:2] == b"f " or s[:2] == b"f\t":
            frows.append(s.split()[1:])
            flines.append(lineno)
            fcount_v.append(len(vrows))
    nv = len(vrows)
    if nv == 0:
        raise _Bad("it has no vertex ('v x y z') lines")
    V = _floats([t for r in vrows for t in r], "a vertex line").reshape(nv, 3)
    lengths = np.array([len(r) for r in frows], dtype=np.int64)
    seen_all = np.array(fcount_v, dtype=np.int64)
    tris, polys, small = np.zeros((0, 3), np.int64), [], int(np.count_nonzero(lengths < 3))
    for size in np.unique(lengths[lengths >= 3]):
        rows = np.flatnonzero(lengths == size)
        tokens = [tok.split(b"/", 1)[0] for r in rows for tok in frows[r]]
        try:
            idx = np.array(tokens, dtype=np.int64).reshape(len(rows), size)
        except (ValueError, OverflowError):
            idx = None
        if idx is None or (idx == 0).any():  # the careful loop below names the line
            for r in rows:
                _obj_face(frows[r], flines[r], fcount_v[r], nv)
            raise _Bad("it has a face that cannot be read")  # pragma: no cover - the loop raised
        idx = np.where(idx > 0, idx - 1, seen_all[rows, None] + idx)
        _check_indices(idx, nv, lambda i, rows=rows, size=size: f"line {flines[rows[i // size]]} (a face)")
        if size == 3:
            tris = idx
        else:
            polys.extend(idx)
    notes = [f"{small} faces with fewer than 3 corners ignored"] if small else []
    return RawMesh(V, tris, polys, np.array(vlines), notes)


def _obj_face(row: list[bytes], lineno: int, seen: int, nv: int) -> np.ndarray:
    """One OBJ face's 0-based indices, with a clear error for index 0, junk or out-of-range indices."""
    idx = _ints([tok.split(b"/", 1)[0] for tok in row], f"line {lineno} (a face)")
    if (idx == 0).any():
        raise _Bad(f"line {lineno} uses vertex index 0, but OBJ indices start at 1",
                   "Write 1-based indices (or negative ones, relative to the last vertex).")
    idx = np.where(idx > 0, idx - 1, seen + idx)
    _check_indices(idx, nv, lambda i: f"line {lineno} (a face)")
    return idx


# --------------------------------------------------------------------------------------------------
# STL


def _read_stl(data: bytes) -> RawMesh:
    if len(data) >= 84:
        count = struct.unpack_from("<I", data, 80)[0]
        if 84 + 50 * count == len(data):
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=count, offset=84)
            corners = rec["v"].reshape(-1, 3).astype(np.float64)
            return _stl_mesh(corners, None)
    head = data[:1024].lstrip()
    if head[:5].lower() != b"solid":
        if len(data) >= 84:
            count = struct.unpack_from("<I", data, 80)[0]
            raise _Bad(f"as binary STL it declares {count} triangles, which needs {84 + 50 * count} bytes, "
                       f"but the file has {len(data)} (the file is truncated or not STL)")
        raise _Bad(f"it is only {len(data)} bytes, too short for a binary STL and not ASCII STL")
    lines = _text_lines(data)
    rows, where = [], []
    for lineno, ln in enumerate(lines, start=1):
        t = ln.split()
        if t and t[0].lower() == b"vertex":
            if len(t) < 4:
                raise _Bad(f"line {lineno} should be 'vertex x y z' but has {len(t) - 1} value(s)")
            rows.append(t[1:4])
            where.append(lineno)
    if len(rows) % 3:
        raise _Bad(f"it has {len(rows)} 'vertex' lines, not a multiple of 3 (the file is truncated?)")
    corners = _floats([t for r in rows for t in r], "a vertex line").reshape(-1, 3)
    return _stl_mesh(corners, np.array(where))


def _stl_mesh(corners: np.ndarray, lines: np.ndarray | None) -> RawMesh:
    if len(corners) == 0:
        return RawMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    finite = np.isfinite(corners).all(axis=1)
    if not finite.all():  # keep them apart, so that the error names them
        return RawMesh(corners, np.arange(len(corners)).reshape(-1, 3), [], lines)
    _, first, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # distinct positions in order of first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    V = corners[first[order]]
    F = rank[inverse.ravel()].reshape(-1, 3)
    return RawMesh(V, F, [], None if lines is None else lines[first[order]])


# --------------------------------------------------------------------------------------------------
# PLY

_PLY_TYPES = {
    b"char": "i1", b"int8": "i1", b"uchar": "u1", b"uint8": "u1", b"short": "i2", b"int16": "i2",
    b"ushort": "u2", b"uint16": "u2", b"int": "i4", b"int32": "i4", b"uint": "u4", b"uint32": "u4",
    b"float": "f4", b"float32": "f4", b"double": "f8", b"float64": "f8",
}


_PLY_HEADER_MAX = 1 << 20


@dataclass
class _PlyElement:
    name: bytes
    count: int
    props: list[tuple[bytes, str, str | None]]  # (name, value type, list count type or None)


def _show(raw: bytes, n: int = 40) -> str:
    return repr(raw.strip()[:n].decode("latin-1"))


_PLY_FORMATS = (b"ascii", b"binary_little_endian", b"binary_big_endian")


def _ply_header(data: bytes) -> tuple[str, list[_PlyElement], int]:
    """Parse and check a PLY header: ``(format, elements, offset of the body)``.

    The grammar checked: ``ply``; a ``format <ascii|binary_little_endian|binary_big_endian> 1.0``
    line before any element; ``element <name> <count>`` with a non-negative integer count and
    at least one property; ``property <type> <name>`` or ``property list <integer type> <type>
    <name>`` with known types and names unique within the element; ``comment`` and ``obj_info``
    lines anywhere; ``end_header``. Element names are unique.
    """
    end = re.search(rb"(?m)^end_header[ \t]*\r?$\n?", data[:_PLY_HEADER_MAX])
    if not end:
        raise _Bad(f"its header has no 'end_header' line within the first {_PLY_HEADER_MAX // 1024} KiB "
                   "(the file is truncated or not PLY)")
    fmt = None
    elements: list[_PlyElement] = []
    for lineno, raw in enumerate(data[: end.start()].split(b"\n")[1:], start=2):
        t = raw.split()
        if not t or t[0] in (b"comment", b"obj_info"):
            continue
        where = f"header line {lineno}"
        if t[0] == b"format":
            if fmt is not None:
                raise _Bad(f"its {where} is a second 'format' line")
            if elements:
                raise _Bad(f"its {where}: the 'format' line must come before the elements")
            if len(t) != 3 or t[1] not in _PLY_FORMATS:
                raise _Bad(f"its {where} is not 'format ascii|binary_little_endian|binary_big_endian 1.0' "
                           f"but {_show(raw)}")
            if t[2] not in (b"1.0", b"1"):
                raise _Bad(f"its {where} declares PLY version {t[2][:10].decode('latin-1')!r}; only 1.0 exists")
            fmt = t[1].decode()
        elif t[0] == b"element":
            if fmt is None:
                raise _Bad(f"its {where} declares an element before the 'format' line")
            if len(t) != 3:
                raise _Bad(f"its {where} should be 'element <name> <count>' but is {_show(raw)}")
            name = t[1][:40].decode("latin-1")
            if not re.fullmatch(rb"\d{1,18}", t[2]):
                raise _Bad(f"element '{name}' has the count {t[2][:20].decode('latin-1')!r}, "
                           "which is not a non-negative integer")
            if any(e.name == t[1] for e in elements):
                raise _Bad(f"its header declares the element '{name}' twice")
            if elements and not elements[-1].props:
                raise _Bad(f"element '{elements[-1].name.decode('latin-1')}' has no properties")
            elements.append(_PlyElement(t[1], int(t[2]), []))
        elif t[0] == b"property":
            if not elements:
                raise _Bad(f"its {where} declares a property before any element")
            el = elements[-1]
            if len(t) >= 2 and t[1] == b"list":
                if len(t) != 5:
                    raise _Bad(f"its {where} should be 'property list <count type> <value type> <name>' "
                               f"but is {_show(raw)}")
                ctype, vtype, pname = t[2], t[3], t[4]
                for ty in (ctype, vtype):
                    if ty not in _PLY_TYPES:
                        raise _Bad(f"its {where} uses the unknown type {ty[:20].decode('latin-1')!r}")
                if _PLY_TYPES[ctype][0] == "f":
                    raise _Bad(f"its {where} declares the list count type '{ctype.decode()}', which is not an "
                               "integer type (use uchar, ushort or uint)")
                if pname in (b"vertex_indices", b"vertex_index") and _PLY_TYPES[vtype][0] == "f":
                    raise _Bad(f"its {where} declares vertex indices of type '{vtype.decode()}', "
                               "which is not an integer type")
                prop = (pname, _PLY_TYPES[vtype], _PLY_TYPES[ctype])
            elif len(t) == 3:
                if t[1] not in _PLY_TYPES:
                    raise _Bad(f"its {where} uses the unknown type {t[1][:20].decode('latin-1')!r}")
                prop = (t[2], _PLY_TYPES[t[1]], None)
            else:
                raise _Bad(f"its {where} should be 'property <type> <name>' but is {_show(raw)}")
            if any(q[0] == prop[0] for q in el.props):
                raise _Bad(f"element '{el.name[:40].decode('latin-1')}' declares the property "
                           f"'{prop[0][:40].decode('latin-1')}' twice")
            el.props.append(prop)
        else:
            raise _Bad(f"its {where} is not a PLY header line: {_show(raw)}")
    if fmt is None:
        raise _Bad("its header has no 'format' line")
    if elements and not elements[-1].props:
        raise _Bad(f"element '{elements[-1].name[:40].decode('latin-1')}' has no properties")
    offset = end.end()
    if fmt != "ascii":
        _check_binary_size(elements, len(data) - offset)
    return fmt, elements, offset


def _check_binary_size(elements: list[_PlyElement], available: int) -> None:
    """Refuse counts that cannot fit in the file: each record needs at least its fixed bytes."""
    need = 0
    for el in elements:
        per = sum(np.dtype(p[2] if p[2] is not None else p[1]).itemsize for p in el.props)
        need += per * el.count
        if need > available:
            raise _Bad(f"its header declares {el.count} '{el.name[:40].decode('latin-1')}' records, which need "
                       f"at least {need} bytes, but the body has {available} (the file is truncated, or the "
                       "counts are wrong)")


def _read_ply(data: bytes) -> RawMesh:
    if not (data[:4] in (b"ply\n", b"ply\r") or data[:3] == b"ply" and data[3:5] == b"\r\n"):
        raise _Bad("it does not start with 'ply'")
    fmt, elements, offset = _ply_header(data)
    names = [e.name for e in elements]
    if b"vertex" not in names:
        raise _Bad("it has no 'vertex' element")
    vel = elements[names.index(b"vertex")]
    pnames = [p[0] for p in vel.props]
    for axis in (b"x", b"y", b"z"):
        if axis not in pnames:
            raise _Bad(f"its vertex element has no '{axis.decode()}' property")
    if fmt == "ascii":
        return _ply_ascii(data[offset:], elements, offset, data)
    return _ply_binary(data, offset, elements, "<" if fmt == "binary_little_endian" else ">")


def _face_prop(el: _PlyElement) -> int:
    lists = [i for i, p in enumerate(el.props) if p[2] is not None]
    for i in lists:
        if el.props[i][0] in (b"vertex_indices", b"vertex_index"):
            return i
    if not lists:
        raise _Bad("its face element has no list of vertex indices")
    return lists[0]


def _ply_ascii(body: bytes, elements: list[_PlyElement], offset: int, data: bytes) -> RawMesh:
    header_lines = data[:offset].count(b"\n")
    lines = [(i, ln) for i, ln in enumerate(body.split(b"\n"), start=header_lines + 1) if ln.strip()]
    total = sum(e.count for e in elements)
    if total > len(lines):
        desc = ", ".join(f"{e.count} {e.name.decode('latin-1')}" for e in elements)
        raise _Bad(f"its header declares {desc} records, but only {len(lines)} data lines follow "
                   "(the file is truncated, or the counts are wrong)")
    pos = 0
    V = F = N = None
    vlines = None
    faces: list[np.ndarray] = []
    for el in elements:
        block = lines[pos : pos + el.count]
        pos += el.count
        if el.name == b"vertex":
            if any(p[2] is not None for p in el.props):
                raise _Bad("its vertex element has list properties, which corrkit does not read",
                           "Export the mesh without per-vertex lists.")
            cols = [p[0] for p in el.props]
            take = [cols.index(a) for a in (b"x", b"y", b"z")]
            rows = [ln.split() for _, ln in block]
            for (lineno, _), t in zip(block, rows, strict=True):
                if len(t) != len(cols):
                    raise _Bad(f"line {lineno} should hold {len(cols)} vertex values but has {len(t)}")
            V = _floats([t[j] for t in rows for j in take], "a vertex line").reshape(el.count, 3)
            vlines = np.array([i for i, _ in block])
            if all(a in cols for a in (b"nx", b"ny", b"nz")):
                take = [cols.index(a) for a in (b"nx", b"ny", b"nz")]
                N = _floats([t[j] for t in rows for j in take], "a vertex line").reshape(el.count, 3)
        elif el.name == b"face":
            fp = _face_prop(el)
            simple = len(el.props) == 1
            frows = [ln.split() for _, ln in block]
            fast = None
            if simple and all(len(t) == 4 and t[0] == b"3" for t in frows):
                try:
                    fast = np.array([x for t in frows for x in t[1:]], dtype=np.int64).reshape(el.count, 3)
                except (ValueError, OverflowError):
                    fast = None
            if fast is not None:
                F = fast
                continue
            for (lineno, _), t in zip(block, frows, strict=True):
                at = 0
                for i, (_, _, ctype) in enumerate(el.props):
                    if ctype is None:
                        at += 1
                        continue
                    try:
                        k = int(t[at])
                    except (ValueError, IndexError):
                        raise _Bad(f"line {lineno} should be a face 'k i1 ... ik'") from None
                    if k < 0 or at + 1 + k > len(t):
                        raise _Bad(f"line {lineno} declares a face of {k} corners but lists fewer")
                    if i == fp:
                        faces.append(_ints(t[at + 1 : at + 1 + k], f"line {lineno} (a face)"))
                    at += 1 + k
    if F is None:
        F, polys, small = _split_polygons(faces)
    else:
        polys, small = [], 0
    nv = len(V)
    _check_indices(F, nv, lambda i: "a face")
    for p in polys:
        _check_indices(p, nv, lambda i: "a face")
    notes = [f"{small} faces with fewer than 3 corners ignored"] if small else []
    return RawMesh(V, F, polys, vlines, notes, N)


def _ply_binary(data: bytes, offset: int, elements: list[_PlyElement], order: str) -> RawMesh:
    V = N = None
    F = np.zeros((0, 3), np.int64)
    polys: list[np.ndarray] = []
    small = 0
    size = len(data)
    for el in elements:
        if el.count == 0:
            continue
        if all(p[2] is None for p in el.props):
            dt = np.dtype([(f"p{i}", order + p[1]) for i, p in enumerate(el.props)])
            need = dt.itemsize * el.count
            if offset + need > size:
                raise _Bad(f"its {el.count} '{el.name.decode('latin-1')}' records need {need} bytes but only "
                           f"{max(size - offset, 0)} remain (the file is truncated)")
            rec = np.frombuffer(data, dtype=dt, count=el.count, offset=offset)
            offset += need
            if el.name == b"vertex":
                cols = [p[0] for p in el.props]
                V = np.stack([rec[f"p{cols.index(a)}"].astype(np.float64) for a in (b"x", b"y", b"z")], axis=1)
                if all(a in cols for a in (b"nx", b"ny", b"nz")):
                    N = np.stack([rec[f"p{cols.index(a)}"].astype(np.float64) for a in (b"nx", b"ny", b"nz")],
                                 axis=1)
            continue
        if el.name == b"vertex":
            raise _Bad("its vertex element has list properties, which corrkit does not read",
                       "Export the mesh without per-vertex lists.")
        fp = _face_prop(el) if el.name == b"face" else -1
        # Fast path: every list has the same length as the first record's.
        fixed, first_len = [], []
        probe = offset
        for name, vtype, ctype in el.props:
            if ctype is None:
                fixed.append((name, order + vtype, None))
                probe += np.dtype(vtype).itemsize
            else:
                if probe + np.dtype(ctype).itemsize > size:
                    raise _Bad(f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                k = int(np.frombuffer(data, dtype=order + ctype, count=1, offset=probe)[0])
                if k < 0 or probe + k * np.dtype(vtype).itemsize > size:
                    raise _Bad(f"its '{el.name.decode('latin-1')}' records are cut short or corrupt "
                               "(the file is truncated)")
                first_len.append(k)
                fixed.append((name, order + vtype, (order + ctype, k)))
                probe += np.dtype(ctype).itemsize + k * np.dtype(vtype).itemsize
        fields = []
        for i, (_, vt, lst) in enumerate(fixed):
            if lst is None:
                fields.append((f"p{i}", vt))
            else:
                fields.append((f"c{i}", lst[0]))
                fields.append((f"p{i}", vt, (lst[1],)))
        dt = np.dtype(fields)
        rec = None
        if offset + dt.itemsize * el.count <= size:
            rec = np.frombuffer(data, dtype=dt, count=el.count, offset=offset)
            if not all((rec[f"c{i}"] == lst[1]).all() for i, (_, _, lst) in enumerate(fixed) if lst is not None):
                rec = None
        if rec is not None:
            offset += dt.itemsize * el.count
            if el.name == b"face":
                k = fixed[fp][2][1]
                arr = rec[f"p{fp}"].astype(np.int64).reshape(el.count, k)
                if k == 3:
                    F = arr
                elif k > 3:
                    polys = list(arr)
                else:
                    small += el.count
            continue
        # General path: record by record (bounded by the file size, so it always ends).
        faces = []
        for _ in range(el.count):
            for i, (_, vtype, ctype) in enumerate(el.props):
                if ctype is None:
                    offset += np.dtype(vtype).itemsize
                    continue
                cs = np.dtype(ctype).itemsize
                if offset + cs > size:
                    raise _Bad(f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                k = int(np.frombuffer(data, dtype=order + ctype, count=1, offset=offset)[0])
                offset += cs
                vs = np.dtype(vtype).itemsize
                if k < 0 or offset + k * vs > size:
                    raise _Bad(f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                if i == fp:
                    faces.append(np.frombuffer(data, dtype=order + vtype, count=k, offset=offset).astype(np.int64))
                offset += k * vs
        if el.name == b"face":
            F, polys, small = _split_polygons(faces)
    if V is None:
        raise _Bad("it has no vertices")
    nv = len(V)
    _check_indices(F, nv, lambda i: "a face")
    for p in polys:
        _check_indices(p, nv, lambda i: "a face")
    notes = [f"{small} faces with fewer than 3 corners ignored"] if small else []
    return RawMesh(V, F, polys, None, notes, N)


_READERS = {".off": _read_off, ".obj": _read_obj, ".stl": _read_stl, ".ply": _read_ply}


def read_mesh_file(path: str | os.PathLike) -> RawMesh:
    """Parse a mesh file into vertices (file order) and faces, checking every count and index.

    Raises :class:`ShapeError` naming the file, the problem and the fix for a missing, empty,
    unsupported, truncated or corrupt file (including face indices out of range). No cleaning.
    """
    from .inputs import check_input_file, read_input_bytes

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        check_input_file(path, "mesh file", ShapeError, "mesh")
        fix = ("Use OFF, PLY, OBJ or STL for meshes, or PLY, .xyz, .pts or .pcd for point clouds (convert "
               "with MeshLab if needed).")
        try:
            with open(path, "rb") as fh:  # a regular file: checked above
                looks = sniff_format(fh.read(1 << 16))
        except OSError:
            looks = None
        if looks:
            fix = f"The content looks like {looks.upper()}: rename the file to .{looks}."
        raise ShapeError(f"unsupported file type '{path.suffix or '(no extension)'}'", path=path, fix=fix)
    data = read_input_bytes(path, "mesh file", ShapeError, "mesh")
    if len(data) == 0:
        raise ShapeError("file is empty", path=path, fix="Re-export the mesh.")
    if not data.strip():
        raise ShapeError("file holds only whitespace", path=path, fix="Re-export the mesh.")
    kind = ext[1:].upper()
    try:
        raw = _READERS[ext](data)
    except _Bad as bad:
        looks = sniff_format(data)
        fix = bad.fix
        if looks and looks != ext[1:]:
            fix = f"The content looks like {looks.upper()}, not {kind}: rename the file to .{looks}."
        raise ShapeError(f"could not be read as {'a' if kind == 'PLY' else 'an'} {kind} mesh: {bad.detail}",
                         path=path, fix=fix) from None
    raw.notes = list(raw.notes)
    return raw


# --------------------------------------------------------------------------------------------------
# Orientation


def orient_coherently(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Faces re-ordered so that neighbours agree and closed components face outward.

    Two triangles sharing a manifold edge (one used by exactly two faces) are coherent when they
    traverse it in opposite directions. Each edge-connected component gets the orientation of its
    largest agreeing part relative to the file: closed components (no boundary or non-manifold edge)
    are then made outward (positive signed volume), open ones keep the orientation of the larger
    area of the file's faces. Returns ``(F, flipped, conflicts)``: ``flipped`` faces were reversed,
    ``conflicts`` manifold edges stay incoherent (the surface is not orientable, e.g. a Moebius strip).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    F = np.asarray(F, dtype=np.int64)
    nf = len(F)
    if nf == 0:
        return F, 0, 0
    a = F.ravel()
    b = F[:, [1, 2, 0]].ravel()
    face = np.repeat(np.arange(nf), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (int(V.shape[0]) + 1) + hi
    forward = a < b
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[starts, len(ks)])
    pair = starts[counts == 2]
    f1, f2 = face[order[pair]], face[order[pair + 1]]
    same_dir = forward[order[pair]] == forward[order[pair + 1]]  # incoherent: must differ in sign
    keep = f1 != f2
    f1, f2, same_dir = f1[keep], f2[keep], same_dir[keep]
    # Graph of faces; weights 1 (agree) or 2 (disagree), plus a root joined to each component.
    G = sp.coo_matrix((np.ones(len(f1)), (f1, f2)), shape=(nf, nf))
    n_comp, comp = connected_components(G, directed=False)
    reps = np.unique(comp, return_index=True)[1]
    root = nf
    rows = np.r_[f1, f2, np.full(len(reps), root)]
    cols = np.r_[f2, f1, reps]
    vals = np.r_[1 + same_dir, 1 + same_dir, np.ones(len(reps))]
    T = sp.csr_matrix((vals, (rows, cols)), shape=(nf + 1, nf + 1))
    T.sum_duplicates()
    _, pred = breadth_first_order(T, root, directed=True, return_predecessors=True)
    pred = pred[:nf].astype(np.int64)
    parity = (np.asarray(T[pred, np.arange(nf)]).ravel() > 1.5).astype(np.int8)
    pred[pred == root] = -1
    # Parity relative to each component's representative, by pointer jumping.
    p = pred.copy()
    for _ in range(64):
        live = p >= 0
        if not live.any():
            break
        idx = np.flatnonzero(live)
        parity[idx] ^= parity[p[idx]]
        p[idx] = p[p[idx]]
    flip = parity.astype(bool)
    # Global sign of every component.
    areas_vec = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = 0.5 * np.linalg.norm(areas_vec, axis=1)
    sign = np.where(flip, -1.0, 1.0)
    boundary = np.zeros(nf, bool)
    boundary[face[order[starts[counts != 2]]]] = True
    for c in np.flatnonzero(counts > 2):
        boundary[face[order[starts[c] : starts[c] + counts[c]]]] = True
    open_comp = np.bincount(comp, weights=boundary, minlength=n_comp) > 0
    centroid = np.zeros((n_comp, 3))
    for d in range(3):
        centroid[:, d] = np.bincount(comp, weights=V[F[:, 0], d] * area, minlength=n_comp)
    centroid /= np.maximum(np.bincount(comp, weights=area, minlength=n_comp), 1e-300)[:, None]
    c0 = V[F[:, 0]] - centroid[comp]
    vol_face = np.einsum("ij,ij->i", c0, areas_vec) / 6.0  # cone volume from the centroid
    vol = np.bincount(comp, weights=vol_face * sign, minlength=n_comp)
    kept_area = np.bincount(comp, weights=area * (sign > 0), minlength=n_comp)
    flipped_area = np.bincount(comp, weights=area * (sign < 0), minlength=n_comp)
    reverse = np.where(open_comp, flipped_area > kept_area, vol < 0)
    flip ^= reverse[comp]
    out = F.copy()
    out[flip] = out[flip][:, ::-1]
    # Remaining conflicts (non-orientable surfaces).
    conflicts = int(np.count_nonzero(same_dir != (flip[f1] ^ flip[f2])))
    return out, int(flip.sum()), conflicts


# --------------------------------------------------------------------------------------------------
# Loading and cleaning


def _nonfinite_problem(raw: RawMesh, path: Path) -> ShapeError:
    bad = ~np.isfinite(raw.vertices).all(axis=1)
    n_bad = int(bad.sum())
    if raw.lines is not None:
        first = ", ".join(str(int(x)) for x in raw.lines[bad][:3])
        problem = f"{n_bad} line(s) hold NaN or infinite coordinates (line {first}{', ...' if n_bad > 3 else ''})"
    else:
        problem = f"{n_bad} vertices have NaN or infinite coordinates"
    return ShapeError(problem, path=path,
                      fix="Repair or remove those vertices in your modelling tool before matching.")


def load_mesh(path: str | os.PathLike, keep_largest_component: bool = False, min_component: float | None = None,
              raw: RawMesh | None = None) -> CleanedMesh:
    """Read a mesh file (OFF, PLY, OBJ, STL), check it and clean it.

    Cleaning merges duplicate vertices, removes unreferenced vertices, duplicate and zero-area faces,
    triangulates polygons (:mod:`corrkit.polygons`) and orients faces coherently, closed components outward (see
    :func:`orient_coherently`). Raises :class:`ShapeError` with a clear message for missing, empty,
    corrupt, truncated or unsupported files, face indices out of range, point clouds, non-finite or
    overflowing coordinates and meshes with fewer than ``MIN_VERTICES`` vertices. Warns
    (:class:`ShapeWarning`) about several connected components (or keeps only the largest one if
    ``keep_largest_component``), non-manifold edges, re-oriented faces and non-orientable surfaces.
    Connected components under ``min_component`` of the largest (default
    :data:`corrkit.components.MIN_COMPONENT`) are dropped with a warning (:mod:`corrkit.components`;
    ``CleanedMesh.removed`` marks their file vertices). ``raw``: the file already parsed.
    """
    import pymeshlab

    from .components import MIN_COMPONENT

    min_component = MIN_COMPONENT if min_component is None else float(min_component)
    path = Path(path)
    raw = read_mesh_file(path) if raw is None else raw
    n_file = len(raw.vertices)
    if n_file == 0:
        raise ShapeError("contains no vertices", path=path, fix="Re-export the mesh.")
    if not np.isfinite(raw.vertices).all():
        raise _nonfinite_problem(raw, path)
    if np.abs(raw.vertices).max() > MAX_COORDINATE:
        raise ShapeError(f"has coordinates as large as {np.abs(raw.vertices).max():.3g}, which overflow "
                         "areas and angles", path=path, fix="Rescale the mesh (e.g. to metres) and re-export it.")
    if raw.n_faces == 0:
        raise ShapeError(
            f"has {n_file} vertices but no faces (a point cloud)",
            path=path,
            fix="corrkit needs a triangle mesh; reconstruct a surface first "
            "(e.g. MeshLab: Filters > Remeshing > Screened Poisson).",
        )

    report: list[str] = list(raw.notes)
    ms = pymeshlab.MeshSet()
    if raw.polygons:
        from .polygons import triangulate_polygons

        # triangulated here: pymeshlab's polygon input hangs on some non-simple polygons
        tris = np.concatenate([raw.triangles, triangulate_polygons(raw.vertices, raw.polygons)])
        report.append(f"{len(raw.polygons)} polygons with more than 3 corners triangulated")
    else:
        tris = raw.triangles
    mesh = pymeshlab.Mesh(raw.vertices, np.ascontiguousarray(tris, dtype=np.int32)) if len(tris) else None
    if mesh is None:
        raise ShapeError("has no faces with three distinct corners", path=path, fix="Re-export the mesh.")
    ms.add_mesh(mesh)
    cur = ms.current_mesh()
    cur.add_vertex_custom_scalar_attribute(np.arange(n_file, dtype=np.float64), "corrkit_index")
    f0 = cur.face_number()
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    ms.meshing_remove_unreferenced_vertices()

    mesh = ms.current_mesh()
    V = np.array(mesh.vertex_matrix(), dtype=np.float64)
    F = np.array(mesh.face_matrix(), dtype=np.int64).reshape(-1, 3)
    clean_to_file = np.rint(mesh.vertex_custom_scalar_attribute_array("corrkit_index")).astype(np.int64)
    del ms, mesh, cur
    # Faces whose corners coincide after merging are degenerate even if pymeshlab kept them.
    from .geometry import face_areas

    good = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
    if len(F):
        good &= face_areas(V, F) > 0
    if not good.all():
        F = F[good]
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    if not used.all():
        remap = -np.ones(len(V), np.int64)
        remap[used] = np.arange(int(used.sum()))
        V, clean_to_file, F = V[used], clean_to_file[used], remap[F]

    if len(F) == 0:
        raise ShapeError(
            "has no faces with non-zero area", path=path, fix="The mesh is degenerate; re-export it."
        )
    if len(V) != n_file:
        report.append(f"{n_file - len(V)} duplicate or unreferenced vertices removed")
    if len(F) != f0:
        report.append(f"{f0 - len(F)} duplicate or zero-area faces removed")

    from .components import split_components
    from .geometry import connected_components, nonmanifold_edge_count

    decision = split_components(connected_components(len(V), F), min_component, keep_largest_component)
    removed = np.zeros(n_file, dtype=bool)
    if not decision.keep.all():
        keep = decision.keep
        removed[clean_to_file[~keep]] = True
        remap = -np.ones(len(V), np.int64)
        remap[keep] = np.arange(int(keep.sum()))
        fkeep = keep[F[:, 0]]
        V, clean_to_file, F = V[keep], clean_to_file[keep], remap[F[fkeep]]
    report.extend(decision.report)
    if len(V) < MIN_VERTICES:
        raise ShapeError(
            f"has only {len(V)} usable vertices (at least {MIN_VERTICES} are needed)",
            path=path,
            fix="Use a finer mesh (e.g. MeshLab: Filters > Remeshing > Subdivision).",
        )
    for message in decision.warnings:
        warnings.warn(f"{path}: {message}.", ShapeWarning, stacklevel=2)
    bad_edges = nonmanifold_edge_count(F)
    if bad_edges:
        warnings.warn(
            f"{path}: has {bad_edges} non-manifold edges (shared by more than two triangles). "
            "The cotangent Laplacian still works, but results near them may be poor; "
            "repair with MeshLab: Filters > Cleaning > Repair non Manifold Edges.",
            ShapeWarning,
            stacklevel=2,
        )
    F, flipped, conflicts = orient_coherently(V, F)
    if flipped:
        report.append(f"{flipped} faces flipped to orient the surface coherently")
        warnings.warn(
            f"{path}: {flipped} of {len(F)} faces had inconsistent or inward orientation and were flipped, so "
            "that neighbouring faces agree and closed surfaces face outward (maps stay orientation-consistent).",
            ShapeWarning,
            stacklevel=2,
        )
    if conflicts:
        warnings.warn(
            f"{path}: the surface is not orientable ({conflicts} edges join faces of opposite orientation "
            "whatever the choice, as on a Moebius strip); the orientation-preserving term of the initial "
            "map is unreliable, so consider --set init.orientation=false.",
            ShapeWarning,
            stacklevel=2,
        )

    # Every file vertex gets a stand-in cleaned vertex: itself, the survivor of its duplicate group,
    # or the nearest kept vertex.
    file_to_clean = -np.ones(n_file, np.int64)
    file_to_clean[clean_to_file] = np.arange(len(V))
    dropped = file_to_clean < 0
    if dropped.any():
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(V).query(raw.vertices[dropped])
        file_to_clean[dropped] = nearest
        exact = np.linalg.norm(V[nearest] - raw.vertices[dropped], axis=1) == 0
        dropped_idx = np.flatnonzero(dropped)
        dropped[dropped_idx[exact]] = False  # merged duplicates are not really dropped
    return CleanedMesh(V, F, clean_to_file, file_to_clean, dropped, report, removed)
