"""Landmark pair files: ``source_index target_index`` per line, 0-based, ``#`` comments.

Indices in files always refer to the mesh files' own vertex order; translate them to cleaned
vertices with :meth:`corrkit.shape.Shape.from_file_indices`.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from .errors import LandmarkError


class LandmarkWarning(UserWarning):
    """A landmark file that can be used but probably not as meant (e.g. it holds no pairs)."""


#: The most landmark pairs accepted. Each landmark adds ``landmark_energies`` (default 16) kernel
#: columns to the initial map's descriptors, so its time grows linearly with their number (about
#: 0.35 s per landmark at 7k vertices on a shared 2-core machine); beyond a few hundred, a
#: pointwise map (``corrkit-app --map``) is the better input. Override: ``CORRKIT_MAX_LANDMARKS``.
MAX_LANDMARKS = 1000


def parse_landmarks(text: str, path: str | os.PathLike | None = None, one_based: bool = False) -> np.ndarray:
    """Parse landmark pair text into an ``(l, 2)`` int64 array of 0-based file indices.

    Each non-blank, non-comment line holds two integers (``source target``), separated by spaces,
    tabs or a comma; ``#`` starts a comment. ``one_based`` subtracts 1. Raises
    :class:`LandmarkError` naming the line for a wrong column count, a non-integer or a negative
    index, and for a vertex used twice on the same side.
    """
    rows: list[tuple[int, int]] = []
    lines_of: list[int] = []
    limit = max_landmarks()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 2:
            raise LandmarkError(
                f"line {lineno} has {len(parts)} column{'s' if len(parts) != 1 else ''}, expected 2 "
                "('source_index target_index')",
                path=path,
                fix="Write one pair of vertex indices per line; use # for comments.",
            )
        try:
            a, b = (int(p) for p in parts)
        except ValueError:
            raise LandmarkError(
                f"line {lineno} is not two integers: {raw.strip()[:60]!r}",
                path=path,
                fix="Write one pair of integer vertex indices per line; use # for comments.",
            ) from None
        if max(abs(a), abs(b)) >= 2**62:
            raise LandmarkError(
                f"line {lineno} has an index too large to be a vertex: {raw.strip()[:60]!r}",
                path=path,
                fix="Check that the file holds vertex indices, 'source target' per line.",
            )
        if a < 0 or b < 0:
            raise LandmarkError(
                f"line {lineno} has a negative index: {raw.strip()[:60]!r}",
                path=path,
                fix="Vertex indices start at 0 (at 1 in a 1-based file, read with --landmarks-one-based).",
            )
        if one_based:
            if a == 0 or b == 0:
                raise LandmarkError(
                    f"line {lineno} holds index 0, but the file is read as 1-based (--landmarks-one-based), "
                    "where indices start at 1",
                    path=path,
                    fix="If the file is 0-based, leave out --landmarks-one-based.",
                )
            a, b = a - 1, b - 1
        rows.append((a, b))
        lines_of.append(lineno)
        if len(rows) > limit:
            check_landmark_count(len(rows), path, at_least=True, limit=limit)
    arr = np.array(rows, dtype=np.int64).reshape(-1, 2)
    for side, label in ((0, "source"), (1, "target")):
        _, first, counts = np.unique(arr[:, side], return_index=True, return_counts=True)
        if (counts > 1).any():
            dup = int(arr[first[counts > 1][0], side])
            where = [lines_of[i] for i in np.flatnonzero(arr[:, side] == dup)]
            raise LandmarkError(
                f"{label} vertex {dup} is used by more than one landmark (lines {', '.join(map(str, where))})",
                path=path,
                fix="Each vertex may be a landmark only once; remove the duplicate line.",
            )
    return arr


def max_landmarks() -> int:
    """:data:`MAX_LANDMARKS`, or the value of ``CORRKIT_MAX_LANDMARKS``."""
    raw = os.environ.get("CORRKIT_MAX_LANDMARKS", "").strip()
    if not raw:
        return MAX_LANDMARKS
    try:
        value = int(raw)
        if value < 0:
            raise ValueError
    except ValueError:
        raise LandmarkError(f"the environment variable CORRKIT_MAX_LANDMARKS={raw!r} is not a count",
                            fix="Set it to a non-negative integer, e.g. CORRKIT_MAX_LANDMARKS=2000.") from None
    return value


def check_landmark_count(count: int, path: str | os.PathLike | None = None, at_least: bool = False,
                         limit: int | None = None) -> None:
    """Raise :class:`LandmarkError` for more than :func:`max_landmarks` landmarks."""
    limit = max_landmarks() if limit is None else limit
    if count > limit:
        raise LandmarkError(
            f"has {'more than ' + str(limit) if at_least else count} landmarks; corrkit uses at most {limit} "
            "(each adds descriptor columns to the initial map, whose time grows with their number)",
            path=path,
            fix="Keep the most reliable landmarks, or raise the limit with CORRKIT_MAX_LANDMARKS if you need them all.",
        )


def read_landmark_bytes(path: Path, kind: str) -> bytes:
    """The bytes of a landmark-like file (a regular file within the size limit, see :mod:`corrkit.inputs`);
    a missing, unreadable, special or oversized file raises :class:`LandmarkError`."""
    from .inputs import read_input_bytes

    return read_input_bytes(path, kind, LandmarkError)


def read_landmarks(path: str | os.PathLike, one_based: bool = False) -> np.ndarray:
    """Read a landmark pair file; see :func:`parse_landmarks`."""
    path = Path(path)
    raw = read_landmark_bytes(path, "landmark file")
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (Windows editors) is not part of line 1
    except UnicodeDecodeError:
        raise LandmarkError(
            "is not a text file", path=path, fix="Landmarks are plain text: 'source target' per line."
        ) from None
    return parse_landmarks(text, path=path, one_based=one_based)


def check_landmarks(pairs: np.ndarray, n_source: int, n_target: int, path: str | os.PathLike | None = None,
                    one_based: bool = False, one_based_option: str = "--landmarks-one-based") -> None:
    """Raise :class:`LandmarkError` if a pair refers to a vertex beyond either mesh file.

    ``pairs`` are 0-based; ``one_based`` says the file was 1-based, so that the message quotes the
    index as the file holds it. ``one_based_option``: how the caller reads a 1-based file, named when
    the file looks 1-based (the CLI's option by default; the app passes its menu command).
    """
    pairs = np.asarray(pairs).reshape(-1, 2)
    check_landmark_count(len(pairs), path)
    base = 1 if one_based else 0
    for side, n, label in ((0, n_source, "source"), (1, n_target, "target")):
        bad = pairs[:, side] >= n
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            fix = f"Check that the landmarks belong to these meshes and are {base}-based."
            if not one_based and int(pairs[:, side].max()) == n and (pairs[:, side] > 0).all():
                fix = ("The largest index equals the vertex count and none is 0: the file looks 1-based; "
                       f"read it with {one_based_option}.")
            raise LandmarkError(
                f"landmark {i + 1} uses {label} vertex {int(pairs[i, side]) + base}, but the {label} mesh has "
                f"only {n} vertices ({base}-based indices {base}..{n - 1 + base})",
                path=path,
                fix=fix,
            )


def drop_landmarks_on_removed_vertices(pairs: np.ndarray, source, target, base: int = 0,
                                       path: str | os.PathLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Leave out the pairs whose vertex is in a piece dropped at load, with one :class:`LandmarkWarning` each.

    ``pairs (l, 2)``: 0-based file indices, already range-checked; ``source``, ``target``: the loaded
    :class:`~corrkit.shape.Shape` objects. A dropped file vertex stands for the nearest kept one
    (``file_to_clean``), so such a landmark would silently pin another place. Returns
    ``(kept pairs, kept mask (l,))``; ``base`` only changes how the message quotes the indices.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    keep = np.ones(len(pairs), dtype=bool)
    where = f"{path}: " if path else ""
    for side, shape, label in ((0, source, "source"), (1, target, "target")):
        on_removed = shape.removed[pairs[:, side]] if len(pairs) else keep[:0]
        for i in np.flatnonzero(on_removed & keep):
            warnings.warn(f"{where}landmark {i + 1} left out: its {label} vertex {int(pairs[i, side]) + base} is in a "
                          f"small piece dropped at load (debris); keep such pieces with min_component=0 "
                          "(--min-component 0), or place the landmark on the shape", LandmarkWarning, stacklevel=2)
        keep &= ~on_removed
    return pairs[keep], keep


def cleaned_landmarks(pairs: np.ndarray, source, target, path: str | os.PathLike | None = None,
                      one_based: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Landmark pairs of file indices as cleaned-vertex pairs for matching: ``(landmarks (l', 2), kept (l,))``.

    The pairs (0-based file indices) are range-checked (:func:`check_landmarks`), those on a piece
    dropped at load are left out with a warning (:func:`drop_landmarks_on_removed_vertices`), and the
    rest are translated with ``file_to_clean``. ``one_based`` only changes how messages quote indices.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    check_landmarks(pairs, source.n_file_vertices, target.n_file_vertices, path=path, one_based=one_based)
    pairs, kept = drop_landmarks_on_removed_vertices(pairs, source, target, int(one_based), path)
    return np.stack([source.file_to_clean[pairs[:, 0]], target.file_to_clean[pairs[:, 1]]], axis=1), kept


def write_landmarks(path: str | os.PathLike, pairs: np.ndarray, names: list[str] | None = None,
                    one_based: bool = False) -> Path:
    """Write pairs (0-based file indices) as text, with a header stating the convention.

    ``one_based`` writes every index plus one (a file that was 1-based stays so; it is read back with
    ``--landmarks-one-based``) and says so in the header.
    """
    path = Path(path)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2) + int(one_based)
    base = "1-based: read with --landmarks-one-based" if one_based else "0-based"
    lines = [f"# corrkit landmarks: source_index target_index ({base}, mesh files' vertex order)"]
    for i, (a, b) in enumerate(pairs):
        name = f"  # {names[i]}" if names and i < len(names) and names[i] else ""
        lines.append(f"{a} {b}{name}")
    from .atomicio import write_text

    write_text(path, "\n".join(lines) + "\n")
    return path
