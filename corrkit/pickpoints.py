"""MeshLab PickPoints (``.pp``) files: named 3D points, snapped to mesh vertices.

A ``.pp`` file is XML written by MeshLab's *PickPoints* editing tool::

    <!DOCTYPE PickedPoints>
    <PickedPoints>
     <DocumentData> ... <DataFileName name="mesh.ply"/> ... </DocumentData>
     <point name="nose" active="1" x="0.1" y="0.2" z="0.3"/>
     ...
    </PickedPoints>

It stores positions, not vertex indices, and one file describes one mesh. Landmark *pairs* come
from two files (one per shape) matched by point name. :func:`snap_to_vertices` turns positions into
the nearest vertices and warns (:class:`SnapWarning`) when a point lies far from the mesh compared
with its mean edge length, the sign of a file that belongs to another mesh or scale.

Indices returned and accepted here are 0-based **file** vertex indices, like every landmark file.
"""

from __future__ import annotations

import datetime as _dt
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from .errors import LandmarkError

if TYPE_CHECKING:
    from .shape import Shape

#: Snap distances above this multiple of the mean edge length give a :class:`SnapWarning`.
SNAP_WARN_FACTOR = 2.0


class SnapWarning(UserWarning):
    """A picked point lies unusually far from the nearest vertex of the mesh."""


@dataclass
class PickedPoint:
    """One named point of a ``.pp`` file: ``position`` is ``(3,)`` float64."""

    name: str
    position: np.ndarray
    active: bool = True


def parse_pp(text: str, path: str | os.PathLike | None = None) -> list[PickedPoint]:
    """Parse the XML text of a PickPoints file into its points, in file order.

    Raises :class:`LandmarkError` for text that is not XML, has no ``PickedPoints`` root, a point
    with missing or non-numeric coordinates, or two points with the same name.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise LandmarkError(
            f"is not a valid MeshLab PickPoints (.pp) XML file ({exc})",
            path=path,
            fix="Save the points again from MeshLab (Edit > PickPoints > Save).",
        ) from None
    if root.tag != "PickedPoints":
        raise LandmarkError(
            f"has root element <{root.tag}>, expected <PickedPoints>",
            path=path,
            fix="This is not a MeshLab PickPoints file.",
        )
    points: list[PickedPoint] = []
    seen: dict[str, int] = {}
    for k, el in enumerate(root.iter("point"), start=1):
        try:
            xyz = np.array([float(el.attrib[c]) for c in "xyz"], dtype=np.float64)
        except KeyError as exc:
            raise LandmarkError(f"point {k} has no {exc.args[0]!r} coordinate", path=path) from None
        except ValueError:
            raise LandmarkError(f"point {k} has a non-numeric coordinate", path=path) from None
        if not np.isfinite(xyz).all():
            raise LandmarkError(f"point {k} has a NaN or infinite coordinate", path=path)
        name = el.attrib.get("name", "").strip() or str(k)
        if name in seen:
            raise LandmarkError(
                f"points {seen[name]} and {k} are both named {name!r}",
                path=path,
                fix="Give every point a unique name: pairs are matched across the two files by name.",
            )
        seen[name] = k
        active = el.attrib.get("active", "1").strip() not in ("0", "false", "False")
        points.append(PickedPoint(name, xyz, active))
    return points


def read_pp(path: str | os.PathLike) -> list[PickedPoint]:
    """Read a MeshLab PickPoints file; see :func:`parse_pp`."""
    from .landmarks import read_landmark_bytes

    path = Path(path)
    raw = read_landmark_bytes(path, "PickPoints file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_pp(text, path=path)


def write_pp(
    path: str | os.PathLike,
    names: list[str],
    positions: np.ndarray,
    mesh_file: str | os.PathLike | None = None,
) -> Path:
    """Write named points ``positions (l, 3)`` as a MeshLab PickPoints file that MeshLab reads."""
    path = Path(path)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(names) != len(positions):
        raise ValueError("need one name per point")
    now = _dt.datetime.now()
    lines = [
        "<!DOCTYPE PickedPoints>",
        "<PickedPoints>",
        " <DocumentData>",
        f'  <DateTime time="{now:%H:%M:%S}" date="{now:%Y-%m-%d}"/>',
        '  <User name="corrkit"/>',
        f"  <DataFileName name={quoteattr(Path(mesh_file).name if mesh_file else '')}/>",
        '  <templateName name=""/>',
        " </DocumentData>",
    ]
    for name, (x, y, z) in zip(names, positions.tolist(), strict=True):
        # repr of a Python float is the shortest text that reads back to the same double.
        lines.append(f' <point x="{x!r}" y="{y!r}" z="{z!r}" active="1" name={quoteattr(str(name))}/>')
    lines.append("</PickedPoints>")
    from .atomicio import write_text

    write_text(path, "\n".join(lines) + "\n")
    return path


def snap_to_vertices(
    shape: Shape,
    positions: np.ndarray,
    names: list[str] | None = None,
    warn_factor: float = SNAP_WARN_FACTOR,
    path: str | os.PathLike | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest vertex of ``shape`` for every point ``positions (l, 3)``.

    Returns ``(file_indices (l,) int64, distances (l,))``: 0-based indices in the mesh file's
    vertex order and the Euclidean snap distances. Warns :class:`SnapWarning` naming the points
    whose distance exceeds ``warn_factor`` times the shape's mean edge length.
    """
    from scipy.spatial import cKDTree

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(positions) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    dist, clean = cKDTree(shape.vertices).query(positions)
    clean = np.asarray(clean, dtype=np.int64)
    limit = warn_factor * float(shape.mean_edge_length)
    far = np.flatnonzero(dist > limit)
    if len(far):
        labels = [names[i] if names else str(i + 1) for i in far[:5]]
        more = f" and {len(far) - 5} more" if len(far) > 5 else ""
        where = f"{os.fspath(path)}: " if path is not None else ""
        warnings.warn(
            f"{where}{len(far)} picked point(s) lie far from mesh '{shape.name}' "
            f"(points {', '.join(labels)}{more}: up to {dist[far].max():.4g}, "
            f"{dist[far].max() / max(shape.mean_edge_length, 1e-300):.1f}x the mean edge length "
            f"{shape.mean_edge_length:.4g}); they were snapped to the nearest vertex. "
            "Check that the file belongs to this mesh and was not scaled or moved.",
            SnapWarning,
            stacklevel=2,
        )
    return shape.to_file_indices(clean).astype(np.int64), np.asarray(dist, dtype=np.float64)


def pair_by_name(
    source_points: list[PickedPoint],
    target_points: list[PickedPoint],
    source_path: str | os.PathLike | None = None,
    target_path: str | os.PathLike | None = None,
) -> tuple[list[str], np.ndarray, np.ndarray, list[str]]:
    """Match two point lists by name, keeping the source file's order; inactive points are skipped.

    Returns ``(names, source_xyz (l, 3), target_xyz (l, 3), notes)``; ``notes`` says in words which
    names had no partner. Raises :class:`LandmarkError` when no name is shared.
    """
    tgt = {p.name: p for p in target_points if p.active}
    names: list[str] = []
    src_xyz: list[np.ndarray] = []
    tgt_xyz: list[np.ndarray] = []
    only_src: list[str] = []
    for p in source_points:
        if not p.active:
            continue
        if p.name in tgt:
            names.append(p.name)
            src_xyz.append(p.position)
            tgt_xyz.append(tgt[p.name].position)
        else:
            only_src.append(p.name)
    src_names = {p.name for p in source_points if p.active}
    only_tgt = [n for n in tgt if n not in src_names]
    if not names and (source_points or target_points):
        raise LandmarkError(
            "the two PickPoints files share no point names "
            f"(source: {', '.join(sorted(src_names)[:5]) or 'none'}; "
            f"target: {', '.join(list(tgt)[:5]) or 'none'})",
            path=source_path,
            fix=f"Name the matching points identically in both files (target file: {target_path}).",
        )
    notes = []
    if only_src:
        notes.append(f"{len(only_src)} source point(s) without a target partner: {', '.join(only_src[:5])}")
    if only_tgt:
        notes.append(f"{len(only_tgt)} target point(s) without a source partner: {', '.join(only_tgt[:5])}")
    skipped = sum(not p.active for p in source_points) + sum(not p.active for p in target_points)
    if skipped:
        notes.append(f"{skipped} inactive point(s) skipped")
    return (
        names,
        np.array(src_xyz, dtype=np.float64).reshape(-1, 3),
        np.array(tgt_xyz, dtype=np.float64).reshape(-1, 3),
        notes,
    )


def read_pp_pair(
    source_pp: str | os.PathLike,
    target_pp: str | os.PathLike,
    source: Shape,
    target: Shape,
    warn_factor: float = SNAP_WARN_FACTOR,
) -> tuple[np.ndarray, list[str], list[str]]:
    """Landmark pairs from two ``.pp`` files (one per shape), matched by point name.

    ``source``/``target`` are :class:`~corrkit.shape.Shape` objects. Returns ``(pairs (l, 2)
    int64 of 0-based file indices, names, notes)``. Raises :class:`LandmarkError` when two points
    snap to the same vertex; warns :class:`SnapWarning` for far points.
    """
    names, s_xyz, t_xyz, notes = pair_by_name(read_pp(source_pp), read_pp(target_pp), source_pp, target_pp)
    s_idx, _ = snap_to_vertices(source, s_xyz, names, warn_factor, path=source_pp)
    t_idx, _ = snap_to_vertices(target, t_xyz, names, warn_factor, path=target_pp)
    for idx, label, p in ((s_idx, "source", source_pp), (t_idx, "target", target_pp)):
        uniq, first, counts = np.unique(idx, return_index=True, return_counts=True)
        if (counts > 1).any():
            v = int(uniq[counts > 1][0])
            clash = [names[i] for i in np.flatnonzero(idx == v)]
            raise LandmarkError(
                f"points {', '.join(map(repr, clash))} snap to the same {label} vertex {v}",
                path=p,
                fix="Move one of them, or use a finer mesh: each vertex can hold one landmark.",
            )
    return np.stack([s_idx, t_idx], axis=1).astype(np.int64).reshape(-1, 2), names, notes


def write_pp_pair(
    source_pp: str | os.PathLike,
    target_pp: str | os.PathLike,
    pairs: np.ndarray,
    names: list[str],
    source: Shape,
    target: Shape,
) -> tuple[Path, Path]:
    """Write landmark pairs (0-based file indices) as two ``.pp`` files, one per shape.

    Each point is placed at its vertex's position and named ``names[i]`` so that
    :func:`read_pp_pair` pairs them again.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    names = [str(n).strip() for n in names]
    if len(names) != len(pairs):
        raise ValueError("need one name per landmark pair")
    if any(not n for n in names) or len(set(names)) != len(names):
        dup = next((n for n in names if not n or names.count(n) > 1), "")
        raise LandmarkError(
            f"landmark names must be unique and non-empty to pair .pp files (problem: {dup!r})",
            path=source_pp,
            fix="Rename the landmarks so that every pair has its own name.",
        )
    out = []
    for side, shape, p in ((0, source, source_pp), (1, target, target_pp)):
        clean = shape.from_file_indices(pairs[:, side], what=f"landmark {'source' if side == 0 else 'target'} index")
        out.append(write_pp(p, list(names), shape.vertices[clean], mesh_file=shape.path))
    return out[0], out[1]


def pp_mesh_name(path: str | os.PathLike) -> str:
    """The mesh file name a ``.pp`` file records (``DataFileName``), or ``""``."""
    from .errors import CorrkitError
    from .inputs import read_input_bytes

    try:
        root = ET.fromstring(read_input_bytes(path, "PickPoints file"))
    except (CorrkitError, ET.ParseError):
        return ""
    el = root.find("./DocumentData/DataFileName")
    return "" if el is None else el.attrib.get("name", "")
