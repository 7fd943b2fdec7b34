"""Reading and writing pointwise and functional maps, always in the files' vertex order."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import MapError


def p2p_to_file_order(p2p: np.ndarray, source, target) -> np.ndarray:
    """A cleaned-vertex map (over target vertices) as a map over the *target file's* vertices.

    Entry ``j`` is the source file's 0-based vertex index matched to target file vertex ``j``.
    ``source``/``target`` are :class:`~corrkit.shape.Shape` objects.
    """
    return source.clean_to_file[np.asarray(p2p)[target.file_to_clean]]


def p2p_from_file_order(p2p_file: np.ndarray, source, target) -> np.ndarray:
    """Inverse of :func:`p2p_to_file_order`: a file-order map to a cleaned-vertex map."""
    p2p_file = np.asarray(p2p_file, dtype=np.int64)
    return source.file_to_clean[p2p_file[target.clean_to_file]]


def write_p2p(
    path: str | os.PathLike,
    p2p_file: np.ndarray,
    one_based: bool = False,
    source_name: str = "source",
    target_name: str = "target",
) -> Path:
    """Write a file-order pointwise map as text (one line per target vertex) or ``.npy``.

    Text files get ``#`` header lines stating the direction and the index base. ``.npy`` files
    are always 0-based.
    """
    path = Path(path)
    p2p_file = np.asarray(p2p_file, dtype=np.int64)
    if path.suffix.lower() == ".npy":
        np.save(path, p2p_file)
        return path
    base = 1 if one_based else 0
    header = (
        f"corrkit point-to-point map: line j (j = 1..{len(p2p_file)}) gives the {target_name} vertex j's\n"
        f"matched vertex of {source_name}, as a {base}-based index in the mesh file's vertex order.\n"
        f"index-base: {base}\ndirection: {target_name} -> {source_name}"
    )
    np.savetxt(path, p2p_file + base, fmt="%d", header=header, comments="# ")
    return path


def read_p2p(path: str | os.PathLike, n_target: int | None = None, n_source: int | None = None,
             one_based: bool | None = None) -> np.ndarray:
    """Read a pointwise map written by :func:`write_p2p`, a ``.npy``, or a plain index list.

    The index base comes from an ``index-base:`` header line when present, else ``one_based``
    (default False; ``.vts`` files default to 1-based). Checks the length against ``n_target`` and
    the range against ``n_source`` when given. Returns 0-based file-order indices.
    """
    path = Path(path)
    if not path.exists():
        raise MapError("map file not found", path=path, fix="Check the path.")
    base = None
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise MapError(f"cannot read .npy map ({exc})", path=path) from None
        base = 0
    else:
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise MapError(f"cannot read map file ({exc})", path=path) from None
        values = []
        for lineno, line in enumerate(text.splitlines(), 1):
            s = line.strip()
            if s.startswith("#"):
                if "index-base:" in s:
                    base = int(s.split("index-base:")[1].split()[0])
                continue
            if not s:
                continue
            first = s.split()[0]
            try:
                values.append(int(first))
            except ValueError:
                raise MapError(f"line {lineno} is not an integer index: {s[:40]!r}", path=path) from None
        arr = np.array(values, dtype=np.int64)
    if base is None:
        base = 1 if (one_based or (one_based is None and path.suffix.lower() == ".vts")) else 0
    arr = np.asarray(arr).astype(np.int64).ravel() - base
    if n_target is not None and len(arr) != n_target:
        raise MapError(
            f"has {len(arr)} entries but the target mesh has {n_target} vertices",
            path=path,
            fix="A map has one line per target vertex; check that it belongs to these meshes.",
        )
    if len(arr) and (arr.min() < 0 or (n_source is not None and arr.max() >= n_source)):
        raise MapError(
            f"has indices outside 0..{(n_source or 0) - 1} after applying index base {base}",
            path=path,
            fix="Check the map's index base (0- or 1-based) and that it refers to these meshes.",
        )
    return arr


def write_fmap(path: str | os.PathLike, C: np.ndarray) -> Path:
    """Write a functional map (k_N x k_M) as ``.npy`` or as text with a header."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        np.save(path, C)
    else:
        np.savetxt(
            path,
            C,
            header=f"corrkit functional map C ({C.shape[0]} x {C.shape[1]}): rows = target basis, "
            "columns = source basis; C maps source spectral coefficients to target ones",
            comments="# ",
        )
    return path


def write_confidence(path: str | os.PathLike, confidence_file: np.ndarray, target_name: str = "target") -> Path:
    """Write one confidence value per target file vertex (file order) as text after a ``#`` header.

    ``confidence_file`` is ``(n_file,)`` in [0, 1], 1 = reliable (see :mod:`corrkit.confidence`).
    """
    path = Path(path)
    values = np.asarray(confidence_file, dtype=np.float64).ravel()
    header = (f"corrkit confidence: line j (j = 1..{len(values)}) gives the confidence of the match of {target_name}\n"
              "vertex j (mesh file's vertex order, j - 1 as a 0-based index), in [0, 1]: 1 = reliable, 0 = unreliable.")
    np.savetxt(path, values, fmt="%.6f", header=header, comments="# ")
    return path


def write_suggestions(path: str | os.PathLike, vertices_file: np.ndarray, target_name: str = "target") -> Path:
    """Write suggested landmark vertices (0-based indices of the target file), most useful first, one per line."""
    path = Path(path)
    values = np.asarray(vertices_file, dtype=np.int64).ravel()
    header = (f"corrkit suggested landmarks: {len(values)} {target_name} vertices, most useful first, where one more\n"
              "landmark pair would help the map most (0-based indices in the mesh file's vertex order).\nindex-base: 0")
    np.savetxt(path, values, fmt="%d", header=header, comments="# ")
    return path
