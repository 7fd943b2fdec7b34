"""Correspondence datasets laid out like FAUST_r (meshes plus template-aligned ``.vts`` ground truth).

Layout: meshes ``DIR/NAME.off`` (or .ply/.obj/.stl, or point clouds .xyz/.pts/.pcd) and ground truth
``DIR/corres/NAME.vts``, one **1-based** vertex index of ``NAME``'s file per line; line k of every file is the
same point (of a common template), so the ground truth of a pair is ``src.vts[k] <-> tgt.vts[k]``. Optional
``corres/NAME.sym.vts`` holds the left-right mirrored points.

Everything this module returns is in *cleaned* vertex indices (see :class:`corrkit.shape.Shape`),
0-based; the file indices are translated with :meth:`Shape.from_file_indices`. Dataset files are
only ever read, never copied.

The dataset root is, in order: an explicit argument, the environment variable
``CORRKIT_DATASETS``, or a ``shared/datasets`` folder next to the repository checkout.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CorrkitError
from .meshio import SHAPE_EXTENSIONS
from .pointio import POINT_CLOUD_EXTENSIONS
from .shape import Shape

#: 0-based ``.vts`` rows of the 5 ground-truth landmarks of the FAUST_r benchmark.
LANDMARK_ROWS = (1, 4537, 307, 3, 783)
#: Shape numbers of the default benchmark (45 pairs) and of the usual FAUST test split (190 pairs).
BENCH_SHAPES = tuple(range(80, 90))
TEST_SHAPES = tuple(range(80, 100))


class DatasetError(CorrkitError):
    """A dataset directory, ground-truth file or pair list is missing or invalid."""


def repo_root() -> Path:
    """The directory holding the ``corrkit`` package (the repository root in a development install)."""
    return Path(__file__).resolve().parent.parent


def datasets_root(root: str | os.PathLike | None = None) -> Path:
    """The datasets root: ``root``, else ``$CORRKIT_DATASETS``, else ``<repo>/../shared/datasets``."""
    if root is not None:
        return Path(root)
    env = os.environ.get("CORRKIT_DATASETS")
    if env:
        return Path(env)
    return (repo_root().parent / "shared" / "datasets").resolve()


def resolve_dataset(path_or_name: str | os.PathLike, root: str | os.PathLike | None = None) -> Path:
    """A dataset directory from a path, or from a name under :func:`datasets_root` (e.g. ``faust_r``)."""
    p = Path(path_or_name)
    if p.is_dir():
        return p
    q = datasets_root(root) / p
    if q.is_dir():
        return q
    raise DatasetError(
        f"dataset '{path_or_name}' not found (looked at {p} and {q})",
        fix="Give the dataset directory (e.g. the faust_r folder of the shared datasets) or set "
        "CORRKIT_DATASETS to the folder that contains it.",
    )


def read_vts(path: str | os.PathLike, one_based: bool = True) -> np.ndarray:
    """Read a ``.vts`` file into a ``(k,)`` int64 array of **0-based file** vertex indices."""
    from .inputs import read_input_text

    path = Path(path)
    text = read_input_text(path, "ground-truth file", DatasetError)
    try:
        values = [int(tok) for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")
                  for tok in line.split()[:1]]
    except ValueError:
        raise DatasetError("ground truth is not a list of integer vertex indices", path=path,
                           fix="Each line of a .vts file holds one vertex index.") from None
    if not values:
        raise DatasetError("ground-truth file is empty", path=path)
    if max(abs(v) for v in values) >= 2**62:
        raise DatasetError("ground truth holds an index too large to be a vertex", path=path,
                           fix="Each line of a .vts file holds one vertex index.")
    idx = np.asarray(values, dtype=np.int64)
    if one_based:
        if idx.min() < 1:
            raise DatasetError("a .vts file is 1-based but holds an index below 1", path=path)
        idx -= 1
    return idx


class CorrespondenceDataset:
    """A folder of meshes with template-aligned ``.vts`` ground truth (e.g. FAUST_r).

    Shapes are loaded on demand and kept in memory (``cache_shapes=False`` returns a fresh
    :class:`Shape` every time, e.g. to time loading). Names are file stems (``tr_reg_080``).
    """

    def __init__(self, directory: str | os.PathLike, cache_shapes: bool = True, one_based: bool = True):
        self.directory = resolve_dataset(directory)
        self.corres = self.directory / "corres"
        self.one_based = one_based
        self.cache_shapes = cache_shapes
        self._shapes: dict[str, Shape] = {}
        self._vts: dict[tuple[str, bool], np.ndarray] = {}
        meshes = {}
        # meshes first: a point cloud beside a mesh of the same stem (a scan of it) never takes its name
        for p in sorted(self.directory.iterdir(), key=lambda p: (p.suffix.lower() in POINT_CLOUD_EXTENSIONS, p)):
            if p.suffix.lower() in SHAPE_EXTENSIONS and p.is_file():
                meshes.setdefault(p.stem, p)
        if not meshes:
            raise DatasetError(f"no meshes or point clouds ({', '.join(SHAPE_EXTENSIONS)}) in the dataset folder",
                               path=self.directory)
        self._meshes = dict(sorted(meshes.items(), key=lambda item: item[1]))  # in file-name order, as before

    def __repr__(self) -> str:
        return f"CorrespondenceDataset({str(self.directory)!r}, {len(self._meshes)} shapes)"

    @property
    def name(self) -> str:
        """The dataset folder's name."""
        return self.directory.name

    def names(self, with_ground_truth: bool = True) -> list[str]:
        """Sorted shape names (those with a ``corres/NAME.vts`` unless ``with_ground_truth=False``)."""
        return [n for n in self._meshes if not with_ground_truth or (self.corres / f"{n}.vts").is_file()]

    def resolve_name(self, token: str | int) -> str:
        """A shape name from a name, a file name with extension, or a shape number (``80``)."""
        tok = str(token).strip()
        stem = Path(tok).stem if Path(tok).suffix.lower() in SHAPE_EXTENSIONS else tok
        if stem in self._meshes:
            return stem
        if re.fullmatch(r"\d+", tok):
            hits = [n for n in self._meshes if (m := re.search(r"(\d+)$", n)) and int(m.group(1)) == int(tok)]
            if len(hits) == 1:
                return hits[0]
        raise DatasetError(f"no shape '{token}' in dataset", path=self.directory,
                           fix=f"Use a name like {next(iter(self._meshes))} or its number.")

    def mesh_path(self, name: str) -> Path:
        """Path of the mesh file of ``name``."""
        return self._meshes[self.resolve_name(name)]

    def number(self, name: str) -> int | None:
        """The trailing number in a shape name (``tr_reg_080`` -> 80), or None."""
        m = re.search(r"(\d+)$", name)
        return int(m.group(1)) if m else None

    def load(self, name: str) -> Shape:
        """The cleaned :class:`Shape` of ``name`` (cached in memory if ``cache_shapes``)."""
        name = self.resolve_name(name)
        if self.cache_shapes and name in self._shapes:
            return self._shapes[name]
        from .errors import ShapeWarning
        from .thread_warnings import thread_warnings

        # FAUST_r has a few non-manifold edges; the benchmark knows, don't warn 45 times. Dropped on this
        # thread alone (a catch_warnings filter would drop every other thread's mesh notes meanwhile).
        with thread_warnings(ShapeWarning):
            shape = Shape.load(self._meshes[name])
        if self.cache_shapes:
            self._shapes[name] = shape
        return shape

    def vts(self, name: str, symmetric: bool = False, shape: Shape | None = None) -> np.ndarray:
        """Ground-truth rows of ``name`` as ``(k,)`` 0-based **cleaned** vertex indices.

        ``symmetric`` reads ``NAME.sym.vts`` (the mirrored points) instead. ``shape`` may pass an
        already loaded Shape (it must be the same mesh) to avoid loading it again.
        """
        name = self.resolve_name(name)
        key = (name, symmetric)
        if key not in self._vts:
            path = self.corres / (f"{name}.sym.vts" if symmetric else f"{name}.vts")
            if not path.is_file():
                raise DatasetError("ground-truth file not found", path=path,
                                   fix="The dataset needs corres/NAME.vts for every shape it evaluates.")
            file_idx = read_vts(path, self.one_based)
            shape = shape if shape is not None else self.load(name)
            try:
                self._vts[key] = shape.from_file_indices(file_idx, what=f"{path.name}: vertex index")
            except CorrkitError as exc:
                raise DatasetError(exc.problem, path=path, fix="Is the .vts file 1-based?") from None
        return self._vts[key]

    def ground_truth(self, source: str, target: str, symmetric: bool = False,
                     shapes: tuple[Shape, Shape] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Aligned ``(gt_source (k,), gt_target (k,))`` cleaned indices: line k corresponds.

        The exact pointwise map target -> source is defined on ``gt_target`` as
        ``p2p[gt_target[k]] = gt_source[k]``. With ``symmetric``, the target's mirrored rows are used
        (the ground truth of a left-right flipped map).
        """
        s_shape, t_shape = shapes if shapes is not None else (None, None)
        gs = self.vts(source, shape=s_shape)
        gt = self.vts(target, symmetric=symmetric, shape=t_shape)
        if len(gs) != len(gt):
            raise DatasetError(f"{source} has {len(gs)} ground-truth rows but {target} has {len(gt)}",
                               path=self.corres)
        return gs, gt

    def landmarks(self, source: str, target: str, rows: Sequence[int] = LANDMARK_ROWS,
                  shapes: tuple[Shape, Shape] | None = None) -> np.ndarray:
        """Ground-truth landmarks ``(l, 2)`` ``[source, target]`` cleaned indices from 0-based ``.vts`` rows."""
        gs, gt = self.ground_truth(source, target, shapes=shapes)
        rows = np.asarray(rows, dtype=np.int64)
        if rows.min() < 0 or rows.max() >= len(gs):
            raise DatasetError(f"landmark rows must be between 0 and {len(gs) - 1}", path=self.corres)
        return np.stack([gs[rows], gt[rows]], axis=1)

    # -- pair lists ----------------------------------------------------------------------------

    def pairs_among(self, numbers: Iterable[int]) -> list[tuple[str, str]]:
        """All unordered pairs ``(i, j)``, ``i < j``, of the shapes with these numbers; source = lower."""
        by_number = {self.number(n): n for n in self.names()}
        chosen = [by_number[k] for k in sorted(set(numbers)) if k in by_number]
        missing = sorted(set(numbers) - set(by_number))
        if missing:
            raise DatasetError(f"shapes numbered {missing} are missing (or have no corres/*.vts)",
                               path=self.directory)
        return list(combinations(chosen, 2))

    def bench_pairs(self) -> list[tuple[str, str]]:
        """The 45 unordered pairs among shapes 80-89 (source = the lower number)."""
        return self.pairs_among(BENCH_SHAPES)

    def test_split_pairs(self) -> list[tuple[str, str]]:
        """All 190 unordered pairs among the test shapes 80-99 (source = the lower number)."""
        return self.pairs_among(TEST_SHAPES)

    def read_pairs(self, path: str | os.PathLike) -> list[tuple[str, str]]:
        """Read a pair list: one ``SOURCE TARGET`` per line (names, file names or numbers).

        Fields are separated by whitespace, tabs or a comma; blank lines and ``#`` comments are
        skipped. The same format as ``faust_r/test_pairs.txt``.
        """
        from .inputs import read_input_text

        path = Path(path)
        lines = read_input_text(path, "pair list", DatasetError).splitlines()
        out = []
        for lineno, line in enumerate(lines, 1):
            line = line.split("#", 1)[0].replace(",", " ").strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) != 2:
                raise DatasetError(f"line {lineno} should hold two shape names, got {line!r}", path=path,
                                   fix="Write one 'source target' pair per line.")
            try:
                out.append((self.resolve_name(parts[0]), self.resolve_name(parts[1])))
            except DatasetError as exc:
                raise DatasetError(f"line {lineno}: {exc.problem}", path=path, fix=exc.fix) from None
        if not out:
            raise DatasetError("the pair list is empty", path=path)
        return out


def load_dataset(path_or_name: str | os.PathLike = "faust_r", **kwargs: Any) -> CorrespondenceDataset:
    """Open a dataset by path or by name under :func:`datasets_root`."""
    return CorrespondenceDataset(path_or_name, **kwargs)


def dataset_available(name: str = "faust_r") -> bool:
    """True if the dataset ``name`` exists under :func:`datasets_root` (for test skips)."""
    return (datasets_root() / name / "corres").is_dir()
