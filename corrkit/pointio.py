"""Reading point clouds: PLY without faces, ``.xyz``/``.pts`` text, and PCD (through Open3D).

Every file is opened through :mod:`corrkit.inputs` (regular files only, size limit of meshes).

- **PLY** with a ``vertex`` element and no faces (optional ``nx ny nz`` normals);
- **.xyz** / **.pts**: one point per line, ``x y z`` then optional columns; a first line holding a
  single integer (the point count of the ``.pts`` convention) is checked against the rows; a first
  line of column names (``x y z``, ``X,Y,Z,Nx,Ny,Nz``: no token is a number) is skipped; lines
  starting with ``#`` or ``//`` are comments. Columns 4-6 are used as normals when every row has
  them and they all have unit length (otherwise they are colours or intensities and are ignored);
- **PCD** (Point Cloud Library): read by Open3D (``pip install open3d``, in the ``app`` extra).

Cleaning (:func:`load_point_cloud`) merges exactly repeated points, checks the coordinates and the
count, and drops floating debris by the rule of :mod:`corrkit.components` on the graph of nearby
points (:func:`corrkit.pointcloud.graph_components`). The result is a
:class:`corrkit.meshio.CleanedMesh` with no faces, whose index maps relate it to the file's points.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import ShapeError, ShapeWarning

if TYPE_CHECKING:
    from .meshformats import RawMesh
    from .meshio import CleanedMesh

#: Extensions read as point clouds only (a PLY is a point cloud when it has no faces).
POINT_CLOUD_EXTENSIONS = (".xyz", ".pts", ".pcd")


def _is_column_header(parts: list[str]) -> bool:
    """True for a line of column names only (no token reads as a number), such as ``x y z``."""
    for token in parts:
        try:
            float(token)
            return False
        except ValueError:
            pass
    return len(parts) >= 3


def _read_text_points(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(points (n, 3), normals (n, 3) or None)`` of an ``.xyz``/``.pts`` file."""
    from .inputs import read_input_text

    text = read_input_text(path, "point-cloud file", ShapeError, "mesh")
    rows, lines = [], []
    declared = header = None
    for lineno, line in enumerate(text.splitlines(), start=1):
        t = line.strip()
        if not t or t.startswith("#") or t.startswith("//"):
            continue
        parts = t.replace(",", " ").split()
        if not rows and header is None and _is_column_header(parts):
            header = lineno  # "x y z" or "X,Y,Z,Nx,Ny,Nz" (scanners, spreadsheets), before or after a count
            continue
        if not rows and declared is None and len(parts) == 1:
            try:
                declared = int(parts[0])
                continue
            except ValueError:
                pass
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            raise ShapeError(f"line {lineno} is not a row of numbers: {t[:60]!r}", path=path,
                             fix="A point-cloud text file holds 'x y z' (and optional numbers) per line.") from None
        lines.append(lineno)
        if len(parts) < 3:
            raise ShapeError(f"line {lineno} has {len(parts)} numbers; a point needs x y z", path=path,
                             fix="Write 'x y z' per line.")
    if not rows:
        raise ShapeError("holds no points", path=path, fix="Write one 'x y z' line per point.")
    if declared is not None and declared != len(rows):
        raise ShapeError(f"its first line declares {declared} points but {len(rows)} follow (the file is "
                         "truncated or the count is wrong)", path=path, fix="Re-export the point cloud.")
    width = min(len(r) for r in rows)
    P = np.array([r[:3] for r in rows], dtype=np.float64)
    normals = None
    if width >= 6:
        N = np.array([r[3:6] for r in rows], dtype=np.float64)
        norm = np.linalg.norm(N, axis=1)
        if np.isfinite(norm).all() and np.abs(norm - 1).max() < 1e-2:
            normals = N
    return P, normals


def _read_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(points, normals or None)`` of a PCD file, read by Open3D."""
    from .inputs import check_input_file

    check_input_file(path, "point-cloud file", ShapeError, "mesh")
    if path.stat().st_size == 0:  # Open3D would print its own colour-coded warning and read nothing
        raise ShapeError("file is empty", path=path, fix="Re-export the point cloud.")
    try:
        import open3d as o3d
    except ImportError:
        raise ShapeError("PCD files are read through Open3D, which is not installed", path=path,
                         fix="pip install open3d (or corrkit[app]), or save the cloud as PLY or .xyz.") from None
    # Open3D's own "[Open3D WARNING] Read PCD failed" lines would precede corrkit's one-line message.
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        pcd = o3d.io.read_point_cloud(str(path), format="pcd")
    P = np.asarray(pcd.points, dtype=np.float64)
    if len(P) == 0:
        raise ShapeError("could not be read as a PCD point cloud, or holds no points", path=path,
                         fix="Re-export the point cloud (PLY or .xyz are read without Open3D).")
    normals = np.asarray(pcd.normals, dtype=np.float64) if pcd.has_normals() else None
    return P, normals


def read_point_cloud_file(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """``(points (n, 3), normals (n, 3) or None)`` of a ``.xyz``, ``.pts`` or ``.pcd`` file, file order."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".pcd":
        return _read_pcd(path)
    if ext in (".xyz", ".pts"):
        return _read_text_points(path)
    raise ShapeError(f"unsupported point-cloud file type '{path.suffix}'", path=path,
                     fix="Use PLY, .xyz, .pts or .pcd.")


def clean_point_cloud(P: np.ndarray, normals: np.ndarray | None, path: Path | None,
                      keep_largest_component: bool = False, min_component: float | None = None) -> CleanedMesh:
    """A :class:`corrkit.meshio.CleanedMesh` (no faces) from a file's points; see the module docstring."""
    from .components import MIN_COMPONENT, split_components
    from .meshio import MAX_COORDINATE, MIN_VERTICES, CleanedMesh
    from .pointcloud import graph_components

    P = np.asarray(P, dtype=np.float64)
    n_file = len(P)
    if n_file == 0:
        raise ShapeError("contains no points", path=path, fix="Re-export the point cloud.")
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        n_bad = int(bad.sum())
        raise ShapeError(f"{n_bad} {'point has' if n_bad == 1 else 'points have'} NaN or infinite coordinates (point "
                         f"{int(np.flatnonzero(bad)[0])}, 0-based)", path=path,
                         fix="Remove those points before matching.")
    if np.abs(P).max() > MAX_COORDINATE:
        raise ShapeError(f"has coordinates as large as {np.abs(P).max():.3g}", path=path,
                         fix="Rescale the point cloud (e.g. to metres) and re-export it.")
    report: list[str] = []
    _, first, inverse = np.unique(P, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.sort(first)  # survivors in file order
    clean_to_file = order
    rank = -np.ones(n_file, np.int64)
    rank[order] = np.arange(len(order))
    file_to_clean = rank[first[inverse]]
    if len(order) != n_file:
        report.append(f"{n_file - len(order)} repeated points merged")
    V = P[clean_to_file]
    N = None if normals is None else np.asarray(normals, dtype=np.float64)[clean_to_file]
    if len(V) < MIN_VERTICES:
        raise ShapeError(f"has only {len(V)} distinct points (at least {MIN_VERTICES} are needed)", path=path,
                         fix="Use a denser point cloud.")
    decision = split_components(graph_components(V), MIN_COMPONENT if min_component is None else min_component,
                                keep_largest_component, unit="points")
    removed = np.zeros(n_file, dtype=bool)
    dropped = np.zeros(n_file, dtype=bool)
    if not decision.keep.all():
        keep = decision.keep
        removed[clean_to_file[~keep]] = True
        removed |= removed[clean_to_file[file_to_clean]]  # repeats of a removed point
        new = -np.ones(len(V), np.int64)
        new[keep] = np.arange(int(keep.sum()))
        V, clean_to_file = V[keep], clean_to_file[keep]
        N = None if N is None else N[keep]
        from scipy.spatial import cKDTree

        mapped = new[file_to_clean]
        lost = mapped < 0
        if lost.any():  # a stand-in for every file point, as for meshes
            mapped[lost] = cKDTree(V).query(P[lost])[1]
        file_to_clean, dropped = mapped, lost
    report.extend(decision.report)
    label = path if path is not None else "point cloud"
    for message in decision.warnings:
        warnings.warn(f"{label}: {message}.", ShapeWarning, stacklevel=3)
    return CleanedMesh(V, np.zeros((0, 3), np.int64), clean_to_file, file_to_clean, dropped, report, removed, N)


def load_point_cloud(path: str | os.PathLike, keep_largest_component: bool = False,
                     min_component: float | None = None, raw: RawMesh | None = None) -> CleanedMesh:
    """Read and clean a point-cloud file (``raw``: a PLY already parsed by :mod:`corrkit.meshio`)."""
    path = Path(path)
    if raw is not None:
        P, normals = raw.vertices, raw.normals
    else:
        P, normals = read_point_cloud_file(path)
    return clean_point_cloud(P, normals, path, keep_largest_component, min_component)
