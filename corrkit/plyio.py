"""The PLY mesh format: the whole header grammar, ASCII and binary bodies, checked before allocating.

Point clouds (a PLY without faces) are read by the same parser; :mod:`corrkit.pointio` decides
what to make of them. Conventions as in :mod:`corrkit.meshformats`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .meshformats import MeshParseError, RawMesh, _check_indices, _floats, _ints, _small_face_notes, _split_polygons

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
        raise MeshParseError(f"its header has no 'end_header' line within the first {_PLY_HEADER_MAX // 1024} KiB "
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
                raise MeshParseError(f"its {where} is a second 'format' line")
            if elements:
                raise MeshParseError(f"its {where}: the 'format' line must come before the elements")
            if len(t) != 3 or t[1] not in _PLY_FORMATS:
                raise MeshParseError(f"its {where} is not 'format ascii|binary_little_endian|binary_big_endian 1.0' "
                           f"but {_show(raw)}")
            if t[2] not in (b"1.0", b"1"):
                raise MeshParseError(
                    f"its {where} declares PLY version {t[2][:10].decode('latin-1')!r}; only 1.0 exists")
            fmt = t[1].decode()
        elif t[0] == b"element":
            if fmt is None:
                raise MeshParseError(f"its {where} declares an element before the 'format' line")
            if len(t) != 3:
                raise MeshParseError(f"its {where} should be 'element <name> <count>' but is {_show(raw)}")
            name = t[1][:40].decode("latin-1")
            if not re.fullmatch(rb"\d{1,18}", t[2]):
                raise MeshParseError(f"element '{name}' has the count {t[2][:20].decode('latin-1')!r}, "
                           "which is not a non-negative integer")
            if any(e.name == t[1] for e in elements):
                raise MeshParseError(f"its header declares the element '{name}' twice")
            if elements and not elements[-1].props:
                raise MeshParseError(f"element '{elements[-1].name.decode('latin-1')}' has no properties")
            elements.append(_PlyElement(t[1], int(t[2]), []))
        elif t[0] == b"property":
            if not elements:
                raise MeshParseError(f"its {where} declares a property before any element")
            el = elements[-1]
            if len(t) >= 2 and t[1] == b"list":
                if len(t) != 5:
                    raise MeshParseError(f"its {where} should be 'property list <count type> <value type> <name>' "
                               f"but is {_show(raw)}")
                ctype, vtype, pname = t[2], t[3], t[4]
                for ty in (ctype, vtype):
                    if ty not in _PLY_TYPES:
                        raise MeshParseError(f"its {where} uses the unknown type {ty[:20].decode('latin-1')!r}")
                if _PLY_TYPES[ctype][0] == "f":
                    raise MeshParseError(
                        f"its {where} declares the list count type '{ctype.decode()}', which is not an "
                               "integer type (use uchar, ushort or uint)")
                if pname in (b"vertex_indices", b"vertex_index") and _PLY_TYPES[vtype][0] == "f":
                    raise MeshParseError(f"its {where} declares vertex indices of type '{vtype.decode()}', "
                               "which is not an integer type")
                prop = (pname, _PLY_TYPES[vtype], _PLY_TYPES[ctype])
            elif len(t) == 3:
                if t[1] not in _PLY_TYPES:
                    raise MeshParseError(f"its {where} uses the unknown type {t[1][:20].decode('latin-1')!r}")
                prop = (t[2], _PLY_TYPES[t[1]], None)
            else:
                raise MeshParseError(f"its {where} should be 'property <type> <name>' but is {_show(raw)}")
            if any(q[0] == prop[0] for q in el.props):
                raise MeshParseError(f"element '{el.name[:40].decode('latin-1')}' declares the property "
                           f"'{prop[0][:40].decode('latin-1')}' twice")
            el.props.append(prop)
        else:
            raise MeshParseError(f"its {where} is not a PLY header line: {_show(raw)}")
    if fmt is None:
        raise MeshParseError("its header has no 'format' line")
    if elements and not elements[-1].props:
        raise MeshParseError(f"element '{elements[-1].name[:40].decode('latin-1')}' has no properties")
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
            raise MeshParseError(
                f"its header declares {el.count} '{el.name[:40].decode('latin-1')}' records, which need "
                       f"at least {need} bytes, but the body has {available} (the file is truncated, or the "
                       "counts are wrong)")


def _read_ply(data: bytes) -> RawMesh:
    if not (data[:4] in (b"ply\n", b"ply\r") or data[:3] == b"ply" and data[3:5] == b"\r\n"):
        raise MeshParseError("it does not start with 'ply'")
    fmt, elements, offset = _ply_header(data)
    names = [e.name for e in elements]
    if b"vertex" not in names:
        raise MeshParseError("it has no 'vertex' element")
    vel = elements[names.index(b"vertex")]
    pnames = [p[0] for p in vel.props]
    for axis in (b"x", b"y", b"z"):
        if axis not in pnames:
            raise MeshParseError(f"its vertex element has no '{axis.decode()}' property")
    if fmt == "ascii":
        return _ply_ascii(data[offset:], elements, offset, data)
    return _ply_binary(data, offset, elements, "<" if fmt == "binary_little_endian" else ">")


def _face_prop(el: _PlyElement) -> int:
    lists = [i for i, p in enumerate(el.props) if p[2] is not None]
    for i in lists:
        if el.props[i][0] in (b"vertex_indices", b"vertex_index"):
            return i
    if not lists:
        raise MeshParseError("its face element has no list of vertex indices")
    return lists[0]


def _ply_mesh(V: np.ndarray, F: np.ndarray, polys: list[np.ndarray], small: int, lines: np.ndarray | None,
              N: np.ndarray | None) -> RawMesh:
    """The mesh of a PLY body (ASCII or binary), its faces' vertex indices checked."""
    nv = len(V)
    _check_indices(F, nv, lambda i: "a face")
    for p in polys:
        _check_indices(p, nv, lambda i: "a face")
    return RawMesh(V, F, polys, lines, _small_face_notes(small), N)


def _ply_ascii(body: bytes, elements: list[_PlyElement], offset: int, data: bytes) -> RawMesh:
    header_lines = data[:offset].count(b"\n")
    lines = [(i, ln) for i, ln in enumerate(body.split(b"\n"), start=header_lines + 1) if ln.strip()]
    total = sum(e.count for e in elements)
    if total > len(lines):
        desc = ", ".join(f"{e.count} {e.name.decode('latin-1')}" for e in elements)
        raise MeshParseError(f"its header declares {desc} records, but only {len(lines)} data lines follow "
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
                raise MeshParseError("its vertex element has list properties, which corrkit does not read",
                           "Export the mesh without per-vertex lists.")
            cols = [p[0] for p in el.props]
            take = [cols.index(a) for a in (b"x", b"y", b"z")]
            rows = [ln.split() for _, ln in block]
            for (lineno, _), t in zip(block, rows, strict=True):
                if len(t) != len(cols):
                    raise MeshParseError(f"line {lineno} should hold {len(cols)} vertex values but has {len(t)}")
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
                        raise MeshParseError(f"line {lineno} should be a face 'k i1 ... ik'") from None
                    if k < 0 or at + 1 + k > len(t):
                        raise MeshParseError(f"line {lineno} declares a face of {k} corners but lists fewer")
                    if i == fp:
                        faces.append(_ints(t[at + 1 : at + 1 + k], f"line {lineno} (a face)"))
                    at += 1 + k
    if F is None:
        F, polys, small = _split_polygons(faces)
    else:
        polys, small = [], 0
    return _ply_mesh(V, F, polys, small, vlines, N)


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
                raise MeshParseError(f"its {el.count} '{el.name.decode('latin-1')}' records need {need} bytes but only "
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
            raise MeshParseError("its vertex element has list properties, which corrkit does not read",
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
                    raise MeshParseError(
                        f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                k = int(np.frombuffer(data, dtype=order + ctype, count=1, offset=probe)[0])
                if k < 0 or probe + k * np.dtype(vtype).itemsize > size:
                    raise MeshParseError(f"its '{el.name.decode('latin-1')}' records are cut short or corrupt "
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
                    raise MeshParseError(
                        f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                k = int(np.frombuffer(data, dtype=order + ctype, count=1, offset=offset)[0])
                offset += cs
                vs = np.dtype(vtype).itemsize
                if k < 0 or offset + k * vs > size:
                    raise MeshParseError(
                        f"its '{el.name.decode('latin-1')}' records are cut short (the file is truncated)")
                if i == fp:
                    faces.append(np.frombuffer(data, dtype=order + vtype, count=k, offset=offset).astype(np.int64))
                offset += k * vs
        if el.name == b"face":
            F, polys, small = _split_polygons(faces)
    if V is None:
        raise MeshParseError("it has no vertices")
    return _ply_mesh(V, F, polys, small, None, N)
