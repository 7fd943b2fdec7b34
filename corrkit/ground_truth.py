"""Ground-truth files: one reader and one set of messages for ``corrkit match``, ``corrkit batch`` and the app.

Ground truth is either one **map file** (one line per target file vertex naming its source vertex;
``-1`` lines have no counterpart and are left out) or **two ``.vts`` files**, the source's and the
target's, line k of each naming one point of its mesh (FAUST's layout, 1-based unless the file says
``# index-base: 0``). Either way it is returned as aligned 0-based *file* indices
``(gt_source (k,), gt_target (k,))``: source file vertex ``gt_source[i]`` matches target file vertex
``gt_target[i]``.

Which lines can be measured is a separate question (:func:`measurable_lines`): a line with a vertex in
a piece dropped at load (``--min-component``, ``--keep-largest``) has no error the map could be judged by.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MapError

__all__ = ["read_ground_truth", "read_map_rows", "read_vts_rows", "pair_vts_rows", "check_rows_fit",
           "order_vts", "measurable_lines"]

WHAT = "ground-truth file"


def read_map_rows(path: str | os.PathLike, n_source: int | None = None, n_target: int | None = None,
                  one_based: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A ground-truth map file as ``(gt_source, gt_target)``, its ``-1`` lines left out.

    The length and range are checked when ``n_source``/``n_target`` are given. A lone ``.vts`` file
    is refused with a hint: it lists points of one mesh, and only its partner says what they match.
    """
    from .mapio import read_p2p

    path = Path(path)
    try:
        gt = read_p2p(path, n_target=n_target, n_source=n_source, one_based=one_based, what=WHAT)
    except MapError:
        if path.suffix.lower() != ".vts":
            raise
        raise MapError("a .vts file alone is not ground truth: it lists points of one mesh", path=path,
                       fix="Give the source's and the target's .vts files together (line k of each is one "
                           "point).") from None
    lines = np.flatnonzero(gt >= 0)  # a -1 line has no counterpart: no error to measure
    return gt[lines], lines


def read_vts_rows(path: str | os.PathLike, one_based: bool | None = None) -> np.ndarray:
    """One ``.vts`` file as 0-based file indices (1-based unless it declares ``index-base: 0``).

    A ``-1`` line is refused: line k of both files names one point of each mesh.
    """
    from .mapio import read_p2p

    rows = read_p2p(path, one_based=one_based, what=WHAT)
    unmatched = np.flatnonzero(rows < 0)
    if len(unmatched):  # read_p2p keeps a map's -1 (no counterpart)
        raise MapError(f"line {int(unmatched[0]) + 1} holds -1 (no counterpart), but line k of both .vts files "
                       f"names one point of each mesh ({len(unmatched)} such lines)", path=path,
                       fix="Remove those lines from both files, or give the ground truth as one map file "
                           "(-1 lines are left out there).")
    return rows


def pair_vts_rows(source_rows: np.ndarray, target_rows: np.ndarray, source_path: str | os.PathLike,
                  target_path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """The two files' rows as one ground truth; refused when their lengths differ."""
    if len(source_rows) != len(target_rows):
        raise MapError(f"has {len(target_rows)} lines but the source's {Path(source_path).name} has "
                       f"{len(source_rows)}", path=target_path,
                       fix="Line k of both .vts files names one point: give files that belong together "
                           "(the source's first).")
    return source_rows, target_rows


def check_rows_fit(gt_source: np.ndarray, gt_target: np.ndarray, source: Any, target: Any,
                   source_path: str | os.PathLike, target_path: str | os.PathLike) -> None:
    """Refuse rows that name vertices a mesh does not have (the file is another mesh's).

    ``source``/``target`` have ``n_file_vertices`` and ``name``. When both files would fit the
    meshes the other way round, the message says so (the two ``.vts`` files were given swapped).
    """
    ns, nt = source.n_file_vertices, target.n_file_vertices
    swapped = (os.fspath(source_path) != os.fspath(target_path) and len(gt_source) > 0
               and gt_source.max() < nt and gt_target.max() < ns)
    for path, rows, shape, side in ((source_path, gt_source, source, "source"),
                                    (target_path, gt_target, target, "target")):
        n = shape.n_file_vertices
        bad = np.flatnonzero((rows < 0) | (rows >= n))  # the first line that does not fit, not the largest
        if not len(bad):
            continue
        fix = ("The two files fit the meshes the other way round: give the source's .vts first." if swapped
               else "Give the ground truth of these two meshes (two .vts files: the source's first).")
        raise MapError(f"cannot belong to the loaded {side} mesh: line {int(bad[0]) + 1} names vertex "
                       f"{int(rows[bad[0]])} (0-based) but {shape.name} has {n} vertices, 0..{n - 1} "
                       f"({len(bad)} of {len(rows)} rows are out of range)", path=path, fix=fix)


def _order_by_name(paths: list[Path], source_name: str, target_name: str) -> list[Path] | None:
    """The two ``.vts`` files as [the source's, the target's] when their names tell (one is named as
    one mesh, the other not as that mesh too), None when they do not (the meshes or the files share a name)."""
    if source_name == target_name:
        return None
    sides = ["source" if p.stem == source_name else "target" if p.stem == target_name else None for p in paths]
    if sides[0] == sides[1]:  # both named as one mesh, or neither as any
        return None
    if sides[0] == "target" or sides[1] == "source":
        return [paths[1], paths[0]]
    return list(paths)


def order_vts(paths: list[str | os.PathLike], source: Any, target: Any, one_based: bool | None = None
              ) -> list[Path]:
    """Two ``.vts`` files as [the source's, the target's]; any other ground truth as given.

    By their names where those tell (a file named as the source's or the target's mesh, the other
    not as the same mesh); else by their rows: the other order only when the given one names vertices
    a mesh does not have and the other does not (:func:`check_rows_fit` then refuses what fits neither).
    ``source``/``target`` have ``n_file_vertices`` and ``name``. Files it cannot read stay as given
    (:func:`read_ground_truth` then says what is wrong with them).
    """
    paths = [Path(p) for p in paths]
    if len(paths) != 2:
        return paths
    by_name = _order_by_name(paths, source.name, target.name)
    if by_name is not None:
        return by_name
    try:
        first, second = (read_vts_rows(p, one_based) for p in paths)
    except (MapError, OSError):  # unreadable: read_ground_truth says why, in the order given
        return paths
    ns, nt = source.n_file_vertices, target.n_file_vertices

    def fits(rows: np.ndarray, n: int) -> bool:
        return bool(len(rows) == 0 or (rows.min() >= 0 and rows.max() < n))

    if not (fits(first, ns) and fits(second, nt)) and fits(second, ns) and fits(first, nt):
        return [paths[1], paths[0]]
    return paths


def read_ground_truth(paths: list[str | os.PathLike], source: Any, target: Any,
                      one_based: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth from one map file or two ``.vts`` files (source first), checked against the meshes:
    ``.vts`` rows a mesh does not have are refused (:func:`check_rows_fit`), and so are two files whose
    names say they are the target's and then the source's (as :func:`order_vts` reads names).

    Returns aligned 0-based file indices ``(gt_source, gt_target)``. ``one_based`` True reads the
    files as 1-based; None uses each file's ``index-base:`` header, else 0 for a map and 1 for a
    ``.vts``. ``source``/``target`` have ``n_file_vertices`` and ``name`` (a :class:`~corrkit.shape.Shape`).
    """
    paths = [Path(p) for p in paths]
    if len(paths) == 1:
        return read_map_rows(paths[0], source.n_file_vertices, target.n_file_vertices, one_based)
    if len(paths) != 2:
        raise MapError(f"ground truth is one map file or two .vts files (source, target), got {len(paths)} files",
                       fix="Give a map file, or the source's and then the target's .vts file.")
    gs, gt = pair_vts_rows(read_vts_rows(paths[0], one_based), read_vts_rows(paths[1], one_based), *paths)
    check_rows_fit(gs, gt, source, target, *paths)  # rows that cannot fit first: the message batch gives too
    named = _order_by_name(paths, source.name, target.name)
    if named is not None and named != paths:  # rows in range either way (meshes of similar sizes): the names tell
        raise MapError(f"the names say this is the target's file and {paths[1].name} the source's (source mesh "
                       f"{source.name}, target mesh {target.name}): the .vts files are given the other way round",
                       path=paths[0], fix="Give the source's .vts file first, then the target's.")
    return gs, gt


def measurable_lines(gt_source: np.ndarray, gt_target: np.ndarray, source: Any, target: Any) -> np.ndarray:
    """``(k,)`` bool: the ground-truth lines whose source and target file vertices were both kept at load.

    A line with a vertex in a dropped piece (``Shape.removed``) has no error to measure:
    ``file_to_clean`` would stand the nearest kept vertex in, and the map is judged on a point it could
    never have matched. A map file's ``-1`` lines are left out earlier (:func:`read_map_rows`).
    """
    keep = np.ones(len(gt_target), dtype=bool)
    for shape, rows in ((source, gt_source), (target, gt_target)):
        removed = getattr(shape, "removed", None)
        if removed is not None and len(removed) == len(shape.file_to_clean):
            keep &= ~np.asarray(removed, dtype=bool)[np.asarray(rows, dtype=np.int64)]
    return keep
