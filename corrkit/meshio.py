"""Reading and cleaning meshes, with an index map back to the file's own vertex order.

The four formats (OFF, PLY, OBJ, STL) are parsed in numpy (:mod:`corrkit.meshformats`,
:mod:`corrkit.plyio`), and every count and index is checked against the data before anything is
allocated: pymeshlab's readers crash the process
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
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ShapeError, ShapeWarning
from .meshformats import MeshParseError, RawMesh, _read_obj, _read_off, _read_stl, sniff_format
from .plyio import _read_ply
from .pointio import POINT_CLOUD_EXTENSIONS

SUPPORTED_EXTENSIONS = (".off", ".ply", ".obj", ".stl")
#: Every file type :meth:`corrkit.shape.Shape.load` reads: the meshes above and the point clouds.
SHAPE_EXTENSIONS = SUPPORTED_EXTENSIONS + POINT_CLOUD_EXTENSIONS
MIN_VERTICES = 50
#: Coordinates beyond this magnitude overflow areas and cotangents (squared twice).
MAX_COORDINATE = 1e75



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
    except MeshParseError as bad:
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
        problem = f"{n_bad} {'vertex has' if n_bad == 1 else 'vertices have'} NaN or infinite coordinates"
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
