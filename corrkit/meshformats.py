"""Parsers of the OFF, OBJ and STL mesh formats, in numpy, and what every parser shares.

Every count and index is checked against the data before anything is allocated (pymeshlab's own
readers crash on face indices out of range, on polygons listing fewer corners than they declare
and on OBJ index 0, and hang on binary STL files with a wrong triangle count). A parser raises
:class:`MeshParseError` with what is wrong; :func:`corrkit.meshio.read_mesh_file` turns it into a
:class:`~corrkit.errors.ShapeError` that names the file. PLY lives in :mod:`corrkit.plyio`.

Vertex order of a file: the order of its vertex records (OFF, OBJ). STL has no shared vertices;
its vertices are the distinct corner positions in order of first appearance.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field

import numpy as np

REEXPORT = "Re-export the mesh from your modelling tool (e.g. MeshLab: File > Export Mesh)."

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


class MeshParseError(Exception):
    """A parse problem, turned into a :class:`ShapeError` with the file's name by the caller."""

    def __init__(self, detail: str, fix: str = REEXPORT):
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
        raise MeshParseError("it contains NUL bytes, so it is not a text file (binary data or a damaged copy)")
    lines = data.split(b"\n")
    if b"#" in data:
        lines = [ln.split(b"#", 1)[0] for ln in lines]
    return lines


def _numbers(tokens: list[bytes], what: str, parse: type[float] | type[int], kind: str, otherwise: str) -> np.ndarray:
    """``tokens`` as a float64 (``parse`` float) or int64 (``parse`` int) array; else a
    :class:`MeshParseError` naming the first token that ``parse`` refuses (``which is not <kind>``),
    or saying ``what holds <otherwise>`` when each token parses alone (too large an integer)."""
    try:
        return np.array(tokens, dtype=np.float64 if parse is float else np.int64)
    except (ValueError, OverflowError):
        for t in tokens:
            try:
                parse(t)
            except ValueError:
                raise MeshParseError(f"{what} holds {t[:30].decode('latin-1')!r}, which is not {kind}") from None
        raise MeshParseError(f"{what} holds {otherwise}") from None


def _floats(tokens: list[bytes], what: str) -> np.ndarray:
    return _numbers(tokens, what, float, "a number", "values that are not numbers")


def _ints(tokens: list[bytes], what: str) -> np.ndarray:
    return _numbers(tokens, what, int, "an integer", "integers that are too large")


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


def _small_face_notes(small: int) -> list[str]:
    """The reader's note for ``small`` faces of fewer than 3 corners, dropped (none when 0)."""
    return [f"{small} faces with fewer than 3 corners ignored"] if small else []


def _check_indices(idx: np.ndarray, n: int, where, written: np.ndarray | None = None) -> None:
    """Refuse 0-based ``idx`` outside ``0..n-1``. ``written``: the indices as the file holds them, for a
    1-based format (OBJ), so that the message quotes what the user sees in the file."""
    bad = (idx < 0) | (idx >= n)
    if bad.any():
        i = int(np.flatnonzero(bad.ravel())[0])
        if written is None:
            raise MeshParseError(
                f"{where(i)} refers to vertex {int(idx.ravel()[i])}, but there are only {n} vertices "
                f"(valid indices 0 to {n - 1})"
            )
        raise MeshParseError(
            f"{where(i)} refers to vertex {int(written.ravel()[i])}, but the file has only {n} vertices "
            f"(OBJ indices run from 1 to {n}; negative ones count back from the last vertex read)"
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
        raise MeshParseError("binary OFF is not supported", "Export the mesh as ASCII OFF, PLY or OBJ.")
    lines = _text_lines(data)
    pos = 0
    while pos < len(lines) and not lines[pos].strip():
        pos += 1
    if pos == len(lines):
        raise MeshParseError("it holds only comments or blank lines")
    head = lines[pos].split()
    m = re.fullmatch(rb"(ST)?(C)?(N)?(4)?(n)?OFF", head[0])
    if not m:
        raise MeshParseError(f"it does not start with an OFF header (found {head[0][:20].decode('latin-1')!r})")
    if m.group(4) or m.group(5):
        raise MeshParseError("4D/nD OFF files are not supported", "Export a 3D OFF, PLY or OBJ mesh.")
    if len(head) > 1 and head[1].upper() == b"BINARY":
        raise MeshParseError("binary OFF is not supported", "Export the mesh as ASCII OFF, PLY or OBJ.")
    counts = head[1:]
    pos += 1
    while len(counts) < 2:
        while pos < len(lines) and not lines[pos].strip():
            pos += 1
        if pos == len(lines):
            raise MeshParseError("the header has no vertex and face counts (the file is truncated?)")
        counts += lines[pos].split()
        pos += 1
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except ValueError:
        shown = b" ".join(counts[:3]).decode("latin-1")[:40]
        raise MeshParseError(f"the counts line {shown!r} is not 'vertices faces edges' integers") from None
    if nv < 0 or nf < 0:
        raise MeshParseError(f"the header declares negative counts ({nv} vertices, {nf} faces)")
    body = [(i, ln) for i, ln in enumerate(lines[pos:], start=pos + 1) if ln.strip()]
    if nv + nf > len(body):
        raise MeshParseError(
            f"the header declares {nv} vertices and {nf} faces, but only {len(body)} data line(s) follow "
            "(the file is truncated, or the counts are wrong)"
        )
    vlines = body[:nv]
    vrows = [ln.split() for _, ln in vlines]
    for (lineno, _), t in zip(vlines, vrows, strict=True):
        if len(t) < 3:
            raise MeshParseError(f"line {lineno} should be a vertex 'x y z' but has {len(t)} value(s)")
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
            raise MeshParseError(f"line {lineno} should be a face 'k i1 ... ik' but starts with "
                       f"{t[0][:20].decode('latin-1')!r}") from None
        if k < 0 or k > len(t) - 1:
            raise MeshParseError(f"line {lineno} declares a face of {k} corners but lists {len(t) - 1} value(s)")
        f = _ints(t[1 : k + 1], f"line {lineno} (a face)")
        _check_indices(f, nv, lambda i, lineno=lineno: f"line {lineno} (a face)")
        faces.append(f)
    T, polys, small = _split_polygons(faces)
    notes = _small_face_notes(small)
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
                raise MeshParseError(f"line {lineno} should be a vertex 'v x y z' but has {len(t) - 1} value(s)")
            vrows.append(t[1:4])
            vlines.append(lineno)
        elif s[:2] == b"f " or s[:2] == b"f\t":
            frows.append(s.split()[1:])
            flines.append(lineno)
            fcount_v.append(len(vrows))
    nv = len(vrows)
    if nv == 0:
        raise MeshParseError("it has no vertex ('v x y z') lines")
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
            raise MeshParseError("it has a face that cannot be read")  # pragma: no cover - the loop raised
        written, idx = idx, np.where(idx > 0, idx - 1, seen_all[rows, None] + idx)
        _check_indices(idx, nv, lambda i, rows=rows, size=size: f"line {flines[rows[i // size]]} (a face)", written)
        if size == 3:
            tris = idx
        else:
            polys.extend(idx)
    notes = _small_face_notes(small)
    return RawMesh(V, tris, polys, np.array(vlines), notes)


def _obj_face(row: list[bytes], lineno: int, seen: int, nv: int) -> np.ndarray:
    """One OBJ face's 0-based indices, with a clear error for index 0, junk or out-of-range indices."""
    idx = _ints([tok.split(b"/", 1)[0] for tok in row], f"line {lineno} (a face)")
    if (idx == 0).any():
        raise MeshParseError(f"line {lineno} uses vertex index 0, but OBJ indices start at 1",
                   "Write 1-based indices (or negative ones, relative to the last vertex).")
    written, idx = idx, np.where(idx > 0, idx - 1, seen + idx)
    _check_indices(idx, nv, lambda i: f"line {lineno} (a face)", written)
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
            raise MeshParseError(f"as binary STL it declares {count} triangles, which needs {84 + 50 * count} bytes, "
                       f"but the file has {len(data)} (the file is truncated or not STL)")
        raise MeshParseError(f"it is only {len(data)} bytes, too short for a binary STL and not ASCII STL")
    lines = _text_lines(data)
    rows, where = [], []
    for lineno, ln in enumerate(lines, start=1):
        t = ln.split()
        if t and t[0].lower() == b"vertex":
            if len(t) < 4:
                raise MeshParseError(f"line {lineno} should be 'vertex x y z' but has {len(t) - 1} value(s)")
            rows.append(t[1:4])
            where.append(lineno)
    if len(rows) % 3:
        raise MeshParseError(f"it has {len(rows)} 'vertex' lines, not a multiple of 3 (the file is truncated?)")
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
