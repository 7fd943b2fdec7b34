"""Loading meshes through pymeshlab, with cleaning and an index map back to the file's order."""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ShapeError, ShapeWarning

SUPPORTED_EXTENSIONS = (".off", ".ply", ".obj", ".stl")
MIN_VERTICES = 50


@dataclass
class CleanedMesh:
    """A cleaned triangle mesh and how its vertices relate to the file's vertices.

    ``clean_to_file[i]`` is the file's 0-based index of cleaned vertex ``i``; ``file_to_clean[j]`` is
    the cleaned vertex standing for file vertex ``j`` (itself, the survivor of a merged duplicate, or
    for a vertex that cleaning dropped, the nearest cleaned vertex); ``dropped[j]`` is True for the
    latter kind. ``report`` lists what cleaning did, in words.
    """

    vertices: np.ndarray
    faces: np.ndarray
    clean_to_file: np.ndarray
    file_to_clean: np.ndarray
    dropped: np.ndarray
    report: list[str]


_NONFINITE = re.compile(rb"(?<![a-z_])[+-]?(nan|inf|infinity)(?![a-z_])")


def _count_nonfinite_lines(path: Path) -> int:
    """Lines of a text mesh file holding a NaN or infinite number (pymeshlab drops them silently)."""
    with open(path, "rb") as fh:
        data = fh.read()
    head = data[:4096]
    if b"\0" in head or b"binary" in head.split(b"end_header")[0]:
        return 0
    return sum(1 for line in data.lower().splitlines() if _NONFINITE.search(line))


def _read_with_pymeshlab(path: Path):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except Exception as exc:  # pymeshlab raises its own exception type, with terse text
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ShapeError(
            f"could not be read as a {path.suffix[1:].upper()} mesh ({detail})",
            path=path,
            fix="The file is corrupt, truncated or not really in this format; re-export it from "
            "your modelling tool (e.g. MeshLab: File > Export Mesh).",
        ) from None
    return ms


def load_mesh(path: str | os.PathLike, keep_largest_component: bool = False) -> CleanedMesh:
    """Read a mesh file (OFF, PLY, OBJ, STL) with pymeshlab and clean it.

    Cleaning merges duplicate vertices, removes unreferenced vertices, duplicate and zero-area faces;
    polygons are triangulated by the reader. Raises :class:`ShapeError` with a clear message for
    missing, empty, corrupt or unsupported files, point clouds, non-finite coordinates and meshes
    with fewer than ``MIN_VERTICES`` vertices. Warns (:class:`ShapeWarning`) about several
    connected components (or keeps only the largest one if ``keep_largest_component``) and about
    non-manifold edges.
    """
    import pymeshlab

    path = Path(path)
    if not path.exists():
        raise ShapeError("file not found", path=path, fix="Check the path and spelling.")
    if path.is_dir():
        raise ShapeError("is a folder, not a mesh file", path=path, fix="Give a mesh file.")
    if path.suffix.lower() not in SUPPORTED_EXTENSIONS:
        raise ShapeError(
            f"unsupported file type '{path.suffix or '(no extension)'}'",
            path=path,
            fix="Use OFF, PLY, OBJ or STL (convert with MeshLab if needed).",
        )
    if path.stat().st_size == 0:
        raise ShapeError("file is empty", path=path, fix="Re-export the mesh.")

    bad_lines = _count_nonfinite_lines(path) if path.suffix.lower() != ".stl" else 0
    if bad_lines:
        raise ShapeError(
            f"{bad_lines} line(s) hold NaN or infinite coordinates",
            path=path,
            fix="Repair or remove those vertices in your modelling tool before matching.",
        )
    ms = _read_with_pymeshlab(path)
    raw = ms.current_mesh()
    n_file = raw.vertex_number()
    if n_file == 0:
        raise ShapeError("contains no vertices", path=path, fix="Re-export the mesh.")
    V_file = np.array(raw.vertex_matrix(), dtype=np.float64)
    if not np.isfinite(V_file).all():
        bad = int((~np.isfinite(V_file).all(axis=1)).sum())
        raise ShapeError(
            f"{bad} vertices have NaN or infinite coordinates",
            path=path,
            fix="Repair or remove those vertices in your modelling tool before matching.",
        )
    if raw.face_number() == 0:
        raise ShapeError(
            f"has {n_file} vertices but no faces (a point cloud)",
            path=path,
            fix="corrkit needs a triangle mesh; reconstruct a surface first "
            "(e.g. MeshLab: Filters > Remeshing > Screened Poisson).",
        )

    report: list[str] = []
    raw.add_vertex_custom_scalar_attribute(np.arange(n_file, dtype=np.float64), "corrkit_index")
    f0 = raw.face_number()
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    ms.meshing_remove_unreferenced_vertices()

    mesh = ms.current_mesh()
    V = np.array(mesh.vertex_matrix(), dtype=np.float64)
    F = np.array(mesh.face_matrix(), dtype=np.int64)
    clean_to_file = np.rint(mesh.vertex_custom_scalar_attribute_array("corrkit_index")).astype(np.int64)
    # Faces whose corners coincide after merging are degenerate even if pymeshlab kept them.
    good = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
    from .geometry import face_areas

    if good.all():
        good = face_areas(V, F) > 0
    else:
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

    from .geometry import connected_components, nonmanifold_edge_count

    labels = connected_components(len(V), F)
    n_comp = int(labels.max()) + 1
    if n_comp > 1:
        sizes = np.bincount(labels)
        if keep_largest_component:
            keep = labels == int(np.argmax(sizes))
            remap = -np.ones(len(V), np.int64)
            remap[keep] = np.arange(int(keep.sum()))
            fkeep = keep[F[:, 0]]
            V, clean_to_file, F = V[keep], clean_to_file[keep], remap[F[fkeep]]
            report.append(f"kept the largest of {n_comp} connected components ({int(keep.sum())} vertices)")
        else:
            warnings.warn(
                f"{path}: has {n_comp} connected components (sizes {sorted(sizes.tolist(), reverse=True)[:5]}). "
                "Spectral matching treats each piece separately and maps may jump between them; "
                "use --set keep_largest=true (or the app's option) to keep only the largest.",
                ShapeWarning,
                stacklevel=2,
            )
    bad_edges = nonmanifold_edge_count(F)
    if bad_edges:
        warnings.warn(
            f"{path}: has {bad_edges} non-manifold edges (shared by more than two triangles). "
            "The cotangent Laplacian still works, but results near them may be poor; "
            "repair with MeshLab: Filters > Cleaning > Repair non Manifold Edges.",
            ShapeWarning,
            stacklevel=2,
        )
    if len(V) < MIN_VERTICES:
        raise ShapeError(
            f"has only {len(V)} usable vertices (at least {MIN_VERTICES} are needed)",
            path=path,
            fix="Use a finer mesh (e.g. MeshLab: Filters > Remeshing > Subdivision).",
        )

    # Every file vertex gets a stand-in cleaned vertex: itself, the survivor of its duplicate group,
    # or the nearest kept vertex.
    file_to_clean = -np.ones(n_file, np.int64)
    file_to_clean[clean_to_file] = np.arange(len(V))
    dropped = file_to_clean < 0
    if dropped.any():
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(V).query(V_file[dropped])
        file_to_clean[dropped] = nearest
        exact = np.linalg.norm(V[nearest] - V_file[dropped], axis=1) == 0
        dropped_idx = np.flatnonzero(dropped)
        dropped[dropped_idx[exact]] = False  # merged duplicates are not really dropped
    del pymeshlab
    return CleanedMesh(V, F, clean_to_file, file_to_clean, dropped, report)
