"""The :class:`Shape`: a cleaned triangle mesh with lazily cached spectral data."""

from __future__ import annotations

import os
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import ShapeError

if TYPE_CHECKING:
    import scipy.sparse as sp


class Shape:
    """A triangle mesh or a point cloud, with cached Laplacian, eigenbasis and helpers.

    A shape without faces (``faces`` None or empty) is a point cloud: its Laplacian is the robust
    point-cloud Laplacian, its normals are read from the file or estimated, and everything that
    needs triangles on a mesh has a point-cloud counterpart (:mod:`corrkit.pointcloud`).

    **Units.** The geometry (``vertices``, ``laplacian``, ``area``, ``mean_edge_length``) is in the
    user's units and is never modified. Everything the matching computes with is the shape
    normalised to unit total area (and, for positions, centred): ``scale = 1 / sqrt(area)``,
    ``mass`` (vertex areas summing to 1), ``eigenbasis`` (eigenpairs of the unit-area shape,
    orthonormal for ``mass``) and ``unit_vertices``. So a map does not depend on the units either
    shape comes in, nor on where it is placed: scaling one shape by any factor, or moving it
    rigidly, changes these quantities only by rounding.

    Attributes
    ----------
    vertices : (n, 3) float64 array (cleaned mesh or point cloud, the user's coordinates).
    faces : (f, 3) int64 array of 0-based indices into ``vertices`` (``(0, 3)`` for a point cloud).
    laplacian_choice : ``auto``, ``cotan`` or ``robust`` as asked; :attr:`laplacian_kind` is the
        one used (:func:`corrkit.pointcloud.resolve_laplacian`).
    name, path : display name and source file (``path`` is None for in-memory shapes).
    clean_to_file : (n,) int64, the file's 0-based vertex index of every cleaned vertex.
    file_to_clean : (n_file,) int64, the cleaned vertex standing for every file vertex.
    removed : (n_file,) bool, the file vertices of dropped connected components (debris, or all but
        the largest with ``keep_largest_component``); they get ``-1`` in exported maps.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray | None,
        name: str = "shape",
        path: str | os.PathLike | None = None,
        clean_to_file: np.ndarray | None = None,
        file_to_clean: np.ndarray | None = None,
        report: list[str] | None = None,
        normals: np.ndarray | None = None,
        laplacian: str = "auto",
        normal_neighbours: int = 12,
    ):
        from .pointcloud import LAPLACIANS

        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.zeros((0, 3), dtype=np.int64) if faces is None or np.size(faces) == 0 else faces
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ShapeError("vertices must be an (n, 3) array")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ShapeError("faces must be an (f, 3) array of triangles")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ShapeError("faces refer to vertices that do not exist")
        if normals is not None:
            normals = np.asarray(normals, dtype=np.float64)
            if normals.shape != self.vertices.shape:
                raise ShapeError("normals must be an (n, 3) array, one per vertex")
        if laplacian not in LAPLACIANS:
            raise ShapeError(f"unknown Laplacian {laplacian!r}", fix=f"Choose one of {', '.join(LAPLACIANS)}.")
        self._given_normals = normals
        #: PCA neighbours of a point cloud's estimated normals (:func:`corrkit.orientation.estimate_normals`;
        #: unused for meshes and for normals from the file). Part of the cache key when not 12.
        self.normal_neighbours = int(normal_neighbours)
        self.laplacian_choice = laplacian
        self.name = name
        self.path = Path(path) if path is not None else None
        n = len(self.vertices)
        self.clean_to_file = np.arange(n) if clean_to_file is None else np.asarray(clean_to_file)
        self.file_to_clean = np.arange(n) if file_to_clean is None else np.asarray(file_to_clean)
        self.cleaning_report = list(report or [])
        #: File vertices of dropped connected components (``-1`` in exported maps).
        self.removed = np.zeros(len(self.file_to_clean), dtype=bool)
        #: The cleaning :meth:`load` applied (its keyword arguments), so that another process can load
        #: the same cleaned shape from :attr:`path` (the app's eigenbasis child does).
        self.cleaning: dict[str, bool | float | None] = {"keep_largest_component": False, "min_component": None}
        self._eig: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def load(cls, path: str | os.PathLike, keep_largest_component: bool = False,
             min_component: float | None = None, laplacian: str = "auto") -> Shape:
        """Load and clean a mesh (OFF, PLY, OBJ, STL) or a point cloud (PLY or OBJ without faces,
        ``.xyz``, ``.pts``, ``.pcd``); see :func:`corrkit.meshio.load_mesh` and
        :mod:`corrkit.pointio`. ``min_component``: connected components with fewer vertices than
        this fraction of the largest are dropped (default :data:`corrkit.components.MIN_COMPONENT`).
        """
        from .meshio import load_mesh, read_mesh_file
        from .pointio import POINT_CLOUD_EXTENSIONS, load_point_cloud

        if Path(path).suffix.lower() in POINT_CLOUD_EXTENSIONS:
            m = load_point_cloud(path, keep_largest_component, min_component)
        else:
            raw = read_mesh_file(path)
            if raw.n_faces == 0 and len(raw.vertices):
                m = load_point_cloud(path, keep_largest_component, min_component, raw=raw)
            else:
                m = load_mesh(path, keep_largest_component, min_component, raw=raw)
        shape = cls(m.vertices, m.faces, Path(path).stem, path, m.clean_to_file, m.file_to_clean, m.report,
                    normals=m.normals, laplacian=laplacian)
        if m.removed is not None:
            shape.removed = np.asarray(m.removed, dtype=bool)
        shape.cleaning = {"keep_largest_component": bool(keep_largest_component), "min_component": min_component}
        return shape

    def __repr__(self) -> str:
        if self.is_point_cloud:
            return f"Shape({self.name!r}, n={self.n_vertices}, point cloud)"
        return f"Shape({self.name!r}, n={self.n_vertices}, f={len(self.faces)})"

    @property
    def is_point_cloud(self) -> bool:
        """True for a shape without faces."""
        return len(self.faces) == 0

    @property
    def normals_estimated(self) -> bool:
        """True for a point cloud whose normals are estimated (the file gave none)."""
        return self.is_point_cloud and self._given_normals is None

    def with_normal_neighbours(self, k: int) -> Shape:
        """This shape with its estimated normals from the PCA of ``k`` neighbours: a new Shape (own normals,
        Laplacian, eigenbasis and cache key) with the same points, cleaning and index maps."""
        other = Shape(self.vertices, self.faces, self.name, self.path, self.clean_to_file, self.file_to_clean,
                      self.cleaning_report, normals=self._given_normals, laplacian=self.laplacian_choice,
                      normal_neighbours=k)
        other.removed, other.cleaning = self.removed, dict(self.cleaning)
        return other

    @cached_property
    def laplacian_kind(self) -> str:
        """The Laplacian in use, ``cotan`` or ``robust`` (``laplacian_choice`` resolved)."""
        from .geometry import nonmanifold_edge_count
        from .pointcloud import resolve_laplacian

        bad = 0 if self.is_point_cloud or self.laplacian_choice != "auto" else nonmanifold_edge_count(self.faces)
        return resolve_laplacian(self.laplacian_choice, self.is_point_cloud, bad)

    @property
    def n_vertices(self) -> int:
        """Number of (cleaned) vertices."""
        return len(self.vertices)

    @property
    def n_file_vertices(self) -> int:
        """Number of vertices in the file as given."""
        return len(self.file_to_clean)

    @cached_property
    def content_key(self) -> str:
        """Content hash of the cleaned shape (positions, faces) and of the Laplacian in use."""
        from .spectral import mesh_key

        key = mesh_key(self.vertices, self.faces)
        if self.laplacian_kind == "cotan":
            return key
        from .pointcloud import point_cloud_laplacian_tag

        extra = (point_cloud_laplacian_tag(self._given_normals, self.normal_neighbours) if self.is_point_cloud
                 else "robust")
        return mesh_key(self.vertices, self.faces, extra)

    @cached_property
    def laplacian(self) -> tuple[sp.csr_matrix, sp.spmatrix]:
        """``(W, A)`` in the user's units: stiffness (unitless) and lumped mass (areas) of the
        :attr:`laplacian_kind` in use.

        ``cotan``: :func:`corrkit.geometry.cotan_laplacian`; ``robust``:
        :func:`corrkit.pointcloud.robust_mesh_laplacian` or, for a point cloud,
        :func:`corrkit.pointcloud.shape_point_cloud_laplacian`. The matching uses ``W`` with the
        unit-area :attr:`mass` instead of ``A``.
        """
        from . import pointcloud

        if self.is_point_cloud:
            return self._point_cloud_laplacians[:2]
        if self.laplacian_kind == "robust":
            return pointcloud.robust_mesh_laplacian(self.vertices, self.faces)
        from .geometry import cotan_laplacian

        return cotan_laplacian(self.vertices, self.faces)

    @cached_property
    def _point_cloud_laplacians(self) -> tuple[sp.csr_matrix, sp.spmatrix, sp.csr_matrix]:
        from .pointcloud import shape_point_cloud_laplacians

        return shape_point_cloud_laplacians(self.vertices, self.normals, given_normals=self._given_normals is not None)

    @property
    def measure_laplacian(self) -> tuple[sp.csr_matrix, sp.spmatrix]:
        """``(W, A)`` that distances are measured on (geodesic errors, the app's distances).

        :attr:`laplacian`, except on a point cloud whose matching Laplacian carries the agreement
        weights (:func:`corrkit.pointcloud.shape_point_cloud_laplacians`): those lengthen geodesics,
        so the unweighted one is used.
        """
        if self.is_point_cloud:
            W, A, W_measure = self._point_cloud_laplacians
            return W_measure, A
        return self.laplacian

    @cached_property
    def normals(self) -> np.ndarray:
        """Unit vertex normals ``(n, 3)``: the file's, else area-weighted face normals (meshes) or
        PCA normals oriented consistently (point clouds, :func:`corrkit.orientation.estimate_normals`)."""
        if self._given_normals is not None:
            N = self._given_normals
            norm = np.linalg.norm(N, axis=1, keepdims=True)
            if (norm > 0).all() and np.isfinite(N).all():
                return N / norm
        if self.is_point_cloud:
            from .orientation import estimate_normals

            return estimate_normals(self.vertices, self.normal_neighbours)
        from .geometry import vertex_normals

        return vertex_normals(self.vertices, self.faces)

    @cached_property
    def mass(self) -> np.ndarray:
        """Lumped vertex areas of the unit-area shape, ``(n,)``, summing to 1 (``A / total area``).

        The eigenbasis is orthonormal for this mass: ``evecs.T @ diag(mass) @ evecs = I``. The
        areas in the user's units are ``laplacian[1].diagonal()``.
        """
        raw = self.laplacian[1].diagonal()
        return raw / raw.sum()

    @cached_property
    def area(self) -> float:
        """Total surface area, in the user's units (squared); of a point cloud, the sum of its
        Laplacian's point areas."""
        if self.is_point_cloud:
            return float(self.laplacian[1].diagonal().sum())
        from .geometry import face_areas

        return float(face_areas(self.vertices, self.faces).sum())

    @cached_property
    def scale(self) -> float:
        """``1 / sqrt(area)``: multiplies a length in the user's units into one of the unit-area shape."""
        area = self.area
        if not np.isfinite(area) or area <= 0:
            raise ShapeError("has no surface area (every triangle is degenerate)", path=self.path,
                             fix="Check the mesh: its triangles must span a surface.")
        return 1.0 / float(np.sqrt(area))

    @cached_property
    def unit_vertices(self) -> np.ndarray:
        """Positions of the unit-area shape: ``(vertices - centroid) * scale``, ``(n, 3)``.

        The centroid is area-weighted. Rescaling or translating the mesh leaves these unchanged (a
        rotation rotates them), and centring keeps float32 distance computations accurate for a
        mesh placed far from the origin.
        """
        centroid = self.mass @ self.vertices
        return (self.vertices - centroid) * self.scale

    @cached_property
    def mean_edge_length(self) -> float:
        """Mean edge length, in the user's units (``* scale`` for the unit-area shape's); of a point
        cloud, :func:`corrkit.pointcloud.mean_spacing`."""
        if self.is_point_cloud:
            from .pointcloud import mean_spacing

            return mean_spacing(self.vertices)
        from .geometry import mean_edge_length

        return mean_edge_length(self.vertices, self.faces)

    def eigenbasis(self, k: int, use_cache: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The first ``k`` Laplace-Beltrami eigenpairs of the unit-area shape ``(evals (k,), evecs (n, k))``.

        Solves ``W phi = lambda diag(mass) phi``: the eigenvalues are those of the mesh in the user's
        units times its area, the eigenvectors those times ``sqrt(area)``, orthonormal for
        :attr:`mass`. Kept in memory (a request for fewer pairs slices the stored ones) and on disk,
        keyed by the mesh content, so a second run on the same shape skips the solve.
        """
        import scipy.sparse as sp

        from .spectral import laplacian_eigenbasis, load_cached, store_cached

        k = int(min(k, self.n_vertices))
        if self._eig is not None and len(self._eig[0]) >= k:
            return self._eig[0][:k], self._eig[1][:, :k]
        found = load_cached(self.content_key, k, self.n_vertices, self.mass, self.laplacian[0]) if use_cache else None
        if found is None:
            from .threads import blas_threads

            W = self.laplacian[0]
            with blas_threads(None):
                found = laplacian_eigenbasis(W, sp.diags(self.mass).tocsr(), k)
            if use_cache:
                store_cached(self.content_key, *found)
        # Rows contiguous, as the disk cache serves them (the solver's are columns contiguous): BLAS products
        # of the two layouts differ in their last bits, so a map depended on where its basis came from; and
        # the refiners' row gathers (Phi[p2p]) are 2-4x faster on rows.
        found = found[0], np.ascontiguousarray(found[1])
        self._eig = found
        return found

    @property
    def eigenpairs_in_memory(self) -> int:
        """How many eigenpairs :meth:`eigenbasis` holds in memory (0 before the first call)."""
        return 0 if self._eig is None else len(self._eig[0])

    def to_file_indices(self, clean_idx: np.ndarray) -> np.ndarray:
        """Translate cleaned-vertex indices to the file's vertex indices (0-based)."""
        return self.clean_to_file[np.asarray(clean_idx)]

    def from_file_indices(self, file_idx: np.ndarray, what: str = "index") -> np.ndarray:
        """Translate file vertex indices (0-based) to cleaned-vertex indices, checking the range."""
        file_idx = np.asarray(file_idx, dtype=np.int64)
        bad = (file_idx < 0) | (file_idx >= self.n_file_vertices)
        if bad.any():
            raise ShapeError(
                f"{what} {int(file_idx[bad][0])} is out of range: the file has "
                f"{self.n_file_vertices} vertices (valid 0-based indices 0..{self.n_file_vertices - 1})",
                path=self.path,
            )
        return self.file_to_clean[file_idx]
