"""What a batch run works on: the collection of shapes and the list of pairs (see :mod:`corrkit.batch`).

A collection is a folder of meshes and point clouds, a glob pattern, or a text file with one path per line (relative
paths are relative to that file's folder). Shapes are named by their file stems. A shape ``NAME`` has
ground truth when ``corres/NAME.vts`` (1-based, template-aligned as in FAUST_r) lies beside its mesh.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

from .datasets import CorrespondenceDataset
from .errors import CorrkitError
from .meshio import SHAPE_EXTENSIONS


class BatchError(CorrkitError):
    """A collection, pair list, option or output folder of a batch run is unusable."""


@dataclass(frozen=True)
class CollectionShape:
    """One mesh of a collection."""

    name: str
    path: Path

    @property
    def vts_path(self) -> Path:
        """Where its template-aligned ground truth would be (``corres/NAME.vts`` beside the mesh)."""
        return self.path.parent / "corres" / f"{self.name}.vts"

    def fingerprint(self) -> dict[str, object]:
        """Name, size and modification time of the mesh file (what a resumed run compares)."""
        try:
            st = self.path.stat()
        except OSError:  # a path only the workers see: the name alone
            return {"name": self.name}
        return {"name": self.name, "size": st.st_size, "mtime_ns": st.st_mtime_ns}


class Collection:
    """The shapes of a batch, in name order."""

    def __init__(self, shapes: list[CollectionShape], origin: str, list_file: Path | None = None):
        by_name: dict[str, CollectionShape] = {}
        for s in shapes:
            if s.name in by_name and by_name[s.name].path != s.path:
                raise BatchError(f"two meshes are both named '{s.name}' ({by_name[s.name].path} and {s.path})",
                                 fix="Shapes are named by their file stems; rename one of them.")
            by_name[s.name] = s
        if not by_name:
            raise BatchError(f"no meshes or point clouds ({', '.join(SHAPE_EXTENSIONS)}) in the collection {origin}",
                             fix="Give a folder of meshes, a glob such as 'scans/*.ply', or a text file of paths.")
        self.shapes = dict(sorted(by_name.items()))
        self.origin = origin
        self.list_file = list_file
        self._meshes, self.directory = self.shapes, origin  # what the shared naming rules read

    def __len__(self) -> int:
        return len(self.shapes)

    def __repr__(self) -> str:
        return f"Collection({self.origin!r}, {len(self)} shapes)"

    @property
    def names(self) -> list[str]:
        """Shape names in name order."""
        return list(self.shapes)

    # A dataset's naming rules (name, file name or trailing number) and pair-list format, shared with
    # corrkit bench: both need only ``_meshes`` and ``directory``.
    resolve_name = CorrespondenceDataset.resolve_name
    read_pairs = CorrespondenceDataset.read_pairs


def _mesh_files(paths) -> list[CollectionShape]:
    return [CollectionShape(p.stem, p) for p in paths if p.suffix.lower() in SHAPE_EXTENSIONS and p.is_file()]


def read_collection(spec: str | os.PathLike) -> Collection:
    """A :class:`Collection` from a folder, a glob pattern, or a text file of mesh paths."""
    text = os.fspath(spec)
    path = Path(text)
    if path.is_dir():
        return Collection(_mesh_files(sorted(path.iterdir())), text)
    if path.is_file() and path.suffix.lower() not in SHAPE_EXTENSIONS:
        return Collection(_read_list(path), text, list_file=path)
    if glob.has_magic(text):
        return Collection(_mesh_files(sorted(Path(p) for p in glob.glob(text))), text)
    if path.is_file():
        raise BatchError("is a single mesh, not a collection", path=path,
                         fix="Give the folder that holds the meshes, a glob, or a text file of paths.")
    raise BatchError("collection not found", path=path,
                     fix="Give a folder of meshes, a glob such as 'scans/*.ply' (quoted), or a text file of paths.")


def _read_list(path: Path) -> list[CollectionShape]:
    """Mesh paths from a text file: one per line, ``#`` comments, relative to the file's folder."""
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise BatchError(f"cannot read the collection list ({exc})", path=path) from None
    out = []
    for lineno, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        p = Path(line).expanduser()
        p = p if p.is_absolute() else path.parent / p
        if p.suffix.lower() not in SHAPE_EXTENSIONS:
            raise BatchError(f"line {lineno}: {line!r} is not a mesh or point-cloud file "
                             f"({', '.join(SHAPE_EXTENSIONS)})", path=path)
        out.append(CollectionShape(p.stem, p))
    return out


def plan_pairs(collection: Collection, pairs: str | os.PathLike | list[tuple[str, str]] | None = "all",
               template: str | None = None) -> list[tuple[str, str]]:
    """The ``(source, target)`` pairs of a run, duplicates removed, in order.

    ``pairs="all"``: every unordered pair in name order, the first name as source. A path: a pair list
    file. A list: pairs by name. ``template``: every other shape to the template, with the template as
    the *target*, so each map file has one line per template vertex (``SHAPE__TEMPLATE.txt`` gives the
    shape's vertex for every template vertex: every shape resampled on the template's vertices).
    """
    if template is not None:
        name = collection.resolve_name(template)
        planned = [(other, name) for other in collection.names if other != name]
    elif isinstance(pairs, str) and pairs == "all":
        planned = list(combinations(collection.names, 2))
    elif isinstance(pairs, (str, os.PathLike)):
        if not Path(pairs).is_file():  # also refuses FIFOs and devices, which would block or never end
            raise BatchError("pair list not found (or not a regular file)", path=pairs,
                             fix="Give a text file with one 'SOURCE TARGET' pair per line.")
        planned = collection.read_pairs(pairs)
    elif pairs is not None:
        planned = [(collection.resolve_name(a), collection.resolve_name(b)) for a, b in pairs]
    else:
        raise BatchError("no pairs: choose --pairs FILE, --all-pairs or --to-template NAME")
    unique = list(dict.fromkeys(planned))
    if not unique:
        raise BatchError("the collection has too few shapes for any pair", fix="A batch needs at least two shapes.")
    return unique


def pair_name(source: str, target: str) -> str:
    """File stem of a pair's outputs: ``SOURCE__TARGET``."""
    return f"{source}__{target}"
