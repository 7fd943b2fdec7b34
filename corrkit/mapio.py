"""Reading and writing pointwise and functional maps, always in the files' vertex order."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import MapError

if TYPE_CHECKING:
    from .shape import Shape


def p2p_to_file_order(p2p: np.ndarray, source: Shape, target: Shape) -> np.ndarray:
    """A cleaned-vertex map (over target vertices) as a map over the *target file's* vertices.

    Entry ``j`` is the source file's 0-based vertex index matched to target file vertex ``j``, or
    ``-1`` where it has no counterpart: an unmatched vertex of a partial pair (``p2p`` holds ``-1``)
    or a vertex of a dropped connected component (``target.removed``).
    ``source``/``target`` are :class:`~corrkit.shape.Shape` objects.
    """
    p = np.asarray(p2p, dtype=np.int64)[target.file_to_clean]
    out = np.where(p >= 0, source.clean_to_file[np.maximum(p, 0)], -1)
    removed = getattr(target, "removed", None)
    if removed is not None and len(removed) == len(out):
        out[removed] = -1
    return out


def confidence_to_file_order(confidence: np.ndarray, target: Shape) -> np.ndarray:
    """A per-cleaned-vertex confidence ``(n,)`` as one value per *target file* vertex.

    Vertices of dropped connected components (``target.removed``: ``-1`` in the map file, see
    :func:`p2p_to_file_order`) get 0, like a partial map's unmatched vertices; every other file vertex
    gets the value of the cleaned vertex standing for it.
    """
    out = np.asarray(confidence, dtype=np.float64)[target.file_to_clean]
    removed = getattr(target, "removed", None)
    if removed is not None and len(removed) == len(out):
        out[removed] = 0.0  # no match in the map file: not "reliable"
    return out


def p2p_from_file_order(p2p_file: np.ndarray, source: Shape, target: Shape) -> np.ndarray:
    """Inverse of :func:`p2p_to_file_order`: a file-order map to a cleaned-vertex map."""
    p2p_file = np.asarray(p2p_file, dtype=np.int64)
    src = p2p_file[target.clean_to_file]
    return np.where(src >= 0, source.file_to_clean[np.maximum(src, 0)], -1)


def write_p2p(
    path: str | os.PathLike,
    p2p_file: np.ndarray,
    one_based: bool = False,
    source_name: str = "source",
    target_name: str = "target",
) -> Path:
    """Write a file-order pointwise map as text (one line per target vertex) or ``.npy``.

    Text files get ``#`` header lines stating the direction and the index base. ``.npy`` files
    are always 0-based. ``-1`` (a target vertex with no counterpart) is written as ``-1`` whatever
    the base.
    """
    from .atomicio import save_npy, save_txt

    path = Path(path)
    p2p_file = np.asarray(p2p_file, dtype=np.int64)
    if path.suffix.lower() == ".npy":
        save_npy(path, p2p_file)
        return path
    base = 1 if one_based else 0
    header = (
        f"corrkit point-to-point map: line j (j = 1..{len(p2p_file)}) gives the {target_name} vertex j's\n"
        f"matched vertex of {source_name}, as a {base}-based index in the mesh file's vertex order.\n"
        f"index-base: {base}\ndirection: {target_name} -> {source_name}\n"
        "-1: no counterpart (a partial shape's unmatched vertex, or a dropped piece), in either base"
    )
    save_txt(path, np.where(p2p_file >= 0, p2p_file + base, -1), fmt="%d", header=header, comments="# ")
    return path


def read_p2p(path: str | os.PathLike, n_target: int | None = None, n_source: int | None = None,
             one_based: bool | None = None, what: str = "map file") -> np.ndarray:
    """Read a pointwise map written by :func:`write_p2p`, a ``.npy``, or a plain index list.

    The index base comes from an ``index-base:`` header line when present, else ``one_based``
    (default False; ``.vts`` files default to 1-based). Checks the length against ``n_target`` and
    the range against ``n_source`` when given. Returns 0-based file-order indices; ``-1`` (no
    counterpart) stays ``-1`` in either base. ``what`` names the file in error messages (e.g.
    ``"ground-truth file"``).
    """
    from .inputs import read_input_bytes

    path = Path(path)
    data = read_input_bytes(path, what, MapError)
    base = None
    if path.suffix.lower() == ".npy":
        arr = _npy_indices(data, path)
        base = 0
    else:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise MapError("is not a text map file (it is not UTF-8 text)", path=path,
                           fix="A map file holds one vertex index per line (or use a .npy array).") from None
        values = []
        for lineno, line in enumerate(text.splitlines(), 1):
            s = line.strip()
            if s.startswith("#"):
                if "index-base:" in s:
                    token = (s.split("index-base:", 1)[1].split() or ["(nothing)"])[0]
                    if token not in ("0", "1"):
                        raise MapError(f"line {lineno} declares index-base {token[:20]!r}; it must be 0 or 1",
                                       path=path, fix="Write '# index-base: 0' or '# index-base: 1'.")
                    base = int(token)
                continue
            if not s:
                continue
            first = s.split()[0]
            try:
                value = int(first)
            except ValueError:
                raise MapError(f"line {lineno} is not an integer index: {s[:40]!r}", path=path,
                               fix="A map file holds one integer vertex index per line.") from None
            if abs(value) >= 2**62:
                raise MapError(f"line {lineno} holds {first[:30]!r}, too large to be a vertex index", path=path,
                               fix="Check that the file is a map (one vertex index per line).")
            values.append(value)
        arr = np.array(values, dtype=np.int64)
    if base is None:
        base = 1 if (one_based or (one_based is None and path.suffix.lower() == ".vts")) else 0
    arr = np.asarray(arr).astype(np.int64).ravel()
    unmatched = arr == -1
    arr = np.where(unmatched, -1, arr - base)
    if n_target is not None and len(arr) != n_target:
        raise MapError(
            f"has {len(arr)} entries but the target mesh has {n_target} vertices",
            path=path,
            fix="A map has one line per target vertex; check that it belongs to these meshes.",
        )
    if len(arr) and ((arr[~unmatched] < 0).any() or (n_source is not None and arr.max() >= n_source)):
        raise MapError(
            (f"has indices outside 0..{n_source - 1}" if n_source is not None else "has negative indices")
            + f" after applying index base {base}",
            path=path,
            fix="Check the map's index base (0- or 1-based) and that it refers to these meshes.",
        )
    return arr


def _npy_indices(data: bytes, path: Path) -> np.ndarray:
    """A 1-D integer array from ``.npy`` bytes (integral floats accepted), or :class:`MapError`."""
    import io

    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - numpy raises many types for damaged files
        raise MapError(f"cannot read .npy map ({type(exc).__name__}: {str(exc)[:80]})", path=path,
                       fix="Write the map again (numpy.save of an integer array).") from None
    if not isinstance(arr, np.ndarray) or arr.ndim == 0 or (arr.ndim == 2 and 1 not in arr.shape) or arr.ndim > 2:
        raise MapError(f"holds an array of shape {getattr(arr, 'shape', '?')}, not a list of indices", path=path,
                       fix="A map is a 1-D array with one source index per target vertex.")
    arr = arr.ravel()
    if arr.dtype.kind in "iu":
        if arr.dtype.kind == "u" and len(arr) and arr.max() >= 2**62:
            raise MapError("holds indices too large to be vertex indices", path=path)
        return arr.astype(np.int64)
    if arr.dtype.kind == "f":
        if not np.isfinite(arr).all() or (arr != np.round(arr)).any() or (len(arr) and np.abs(arr).max() >= 2**53):
            raise MapError("holds fractional, NaN or infinite values where vertex indices belong", path=path,
                           fix="A map holds integer vertex indices.")
        return arr.astype(np.int64)
    raise MapError(f"holds values of type {arr.dtype}, not integer vertex indices", path=path,
                   fix="A map is an integer array.")


def write_fmap(path: str | os.PathLike, C: np.ndarray) -> Path:
    """Write a functional map (k_N x k_M) as ``.npy`` or as text with a header."""
    from .atomicio import save_npy, save_txt

    path = Path(path)
    if path.suffix.lower() == ".npy":
        save_npy(path, C)
    else:
        save_txt(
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
    from .atomicio import save_txt

    save_txt(path, values, fmt="%.6f", header=header, comments="# ")
    return path


def write_suggestions(path: str | os.PathLike, vertices_file: np.ndarray, target_name: str = "target") -> Path:
    """Write suggested landmark vertices (0-based indices of the target file), most useful first, one per line."""
    path = Path(path)
    values = np.asarray(vertices_file, dtype=np.int64).ravel()
    header = (f"corrkit suggested landmarks: {len(values)} {target_name} vertices, most useful first, where one more\n"
              "landmark pair would help the map most (0-based indices in the mesh file's vertex order).\nindex-base: 0")
    from .atomicio import save_txt

    save_txt(path, values, fmt="%d", header=header, comments="# ")
    return path
