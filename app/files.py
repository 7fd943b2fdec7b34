"""File handling for the app (Qt-free): ground truth, landmark files, drop classification, samples."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from corrkit.errors import LandmarkError, MapError
from corrkit.meshio import SHAPE_EXTENSIONS

from .model import GroundTruth

MAP_EXTENSIONS = (".map", ".npy", ".p2p")


def read_map(path: str | os.PathLike, source, target, one_based: bool | None = None) -> np.ndarray:
    """A map file (one line per target file vertex, see :func:`corrkit.mapio.read_p2p`) as a cleaned map.

    ``one_based``: the file's indices start at 1 (an ``index-base:`` header line decides when present)."""
    from corrkit.mapio import p2p_from_file_order, read_p2p

    p2p_file = read_p2p(path, target.n_file_vertices, source.n_file_vertices, one_based=one_based)
    return p2p_from_file_order(p2p_file, source, target)


def map_looks_one_based(path: str | os.PathLike, source, target) -> bool:
    """True when a map file refused as 0-based reads as 1-based: one line per target vertex, no index 0,
    the largest equal to the source's vertex count (a MATLAB export, for example), and read as 1-based
    it fits (not so a ``.npy`` or a file whose ``index-base: 0`` header fixes its base)."""
    from corrkit.errors import CorrkitError
    from corrkit.mapio import read_p2p

    try:
        values = read_p2p(path, target.n_file_vertices)
        matched = values[values >= 0]
        if not len(matched) or int(matched.min()) < 1 or int(matched.max()) != source.n_file_vertices:
            return False
        read_p2p(path, target.n_file_vertices, source.n_file_vertices, one_based=True)  # a fixed base 0 raises
        return True
    except CorrkitError:
        return False


def read_ground_truth(paths: list[str | os.PathLike], source, target) -> GroundTruth:
    """Ground truth from a map file, or from two ``.vts`` files (source first; line k of each is one point).

    Read and checked by :func:`corrkit.ground_truth.read_ground_truth` (``.vts`` files are 1-based
    unless they carry an ``index-base:`` header). Every line is one row of the
    :class:`~.model.GroundTruth` (FAUST lists some remeshed vertices on several lines), but for a
    line with a vertex dropped with its piece (no error to measure, as in ``corrkit match``).
    """
    from corrkit.ground_truth import measurable_lines
    from corrkit.ground_truth import read_ground_truth as read_rows

    paths = [Path(p) for p in paths]
    try:
        gs_file, gt_file = read_rows(paths, source, target)
    except MapError as exc:  # the app's message says that the pair on screen is untouched
        raise MapError(exc.problem, path=exc.path, fix=f"Ground truth was refused; nothing else changed. {exc.fix}"
                       ) from None
    keep = measurable_lines(gs_file, gt_file, source, target)
    if not keep.any():  # no row to colour or average (the error colours failed on none)
        raise MapError("has no line that can be measured: every line is -1 (no counterpart) or names a vertex "
                       "in a piece dropped at load", path=paths[-1],
                       fix="Ground truth was refused; nothing else changed. Give the ground truth of these two "
                           "meshes (lower Min component in the pipeline panel to keep small pieces).")
    s_clean, t_clean = source.file_to_clean[gs_file[keep]], target.file_to_clean[gt_file[keep]]
    # Every row is kept (errors are averaged over rows); the dense map takes each vertex's first row.
    covered, first = np.unique(t_clean, return_index=True)
    dense = None
    if len(covered) == target.n_vertices:
        dense = np.empty(target.n_vertices, np.int64)
        dense[covered] = s_clean[first]
    label = paths[0].name if len(paths) == 1 else f"{paths[0].name} + {paths[1].name}"
    return GroundTruth(t_clean, s_clean, label, dense)


def parse_landmark_names(text: str) -> list[str]:
    """Names from trailing ``# name`` comments of a pair file, one entry per pair line (maybe "")."""
    names = []
    for raw in text.splitlines():
        body, _, comment = raw.partition("#")
        if body.replace(",", " ").strip():
            names.append(comment.strip())
    return names


def assign_pp_files(paths: list[Path], source, target) -> tuple[Path, Path]:
    """Which of two ``.pp`` files belongs to the source and which to the target.

    Uses the mesh file name recorded in each file, then the file names (MeshLab names them
    ``<mesh>_picked_points.pp``), else the given order.
    """
    from corrkit.pickpoints import pp_mesh_name

    a, b = (Path(p) for p in paths)
    s_name = Path(source.path).name if source.path else ""
    t_name = Path(target.path).name if target.path else ""
    ma, mb = pp_mesh_name(a), pp_mesh_name(b)
    if s_name and t_name and s_name != t_name:
        if ma == t_name or mb == s_name:
            return b, a
        if ma == s_name or mb == t_name:
            return a, b
    s_stem, t_stem = Path(s_name).stem, Path(t_name).stem
    if s_stem and t_stem and s_stem != t_stem:
        if a.stem.startswith(t_stem) and not a.stem.startswith(s_stem):
            return b, a
    return a, b


def read_landmark_files(paths: list[str | os.PathLike], source, target,
                        one_based: bool = False) -> tuple[np.ndarray, list[str], list[str]]:
    """Landmarks from one pair text file (``one_based``: its indices start at 1) or two MeshLab ``.pp`` files.

    Returns ``(pairs (l, 2) 0-based file indices, names, notes)``; raises LandmarkError.
    """
    from corrkit.landmarks import check_landmarks, drop_landmarks_on_removed_vertices, read_landmarks

    paths = [Path(p) for p in paths]
    if all(p.suffix.lower() == ".pp" for p in paths):
        if len(paths) != 2:
            raise LandmarkError(
                "MeshLab .pp landmarks need two files, one per shape",
                path=paths[0] if paths else None,
                fix="Select the source's and the target's .pp files together.",
            )
        from corrkit.pickpoints import read_pp_pair

        s_pp, t_pp = assign_pp_files(paths, source, target)
        # (picked points snap to kept vertices: none can lie on a piece dropped at load)
        pairs, names, notes = read_pp_pair(s_pp, t_pp, source, target)
        return pairs, names, [f"source: {s_pp.name}, target: {t_pp.name}", *notes]
    if len(paths) != 1:
        raise LandmarkError("give one landmark pair file (.txt) or two MeshLab .pp files")
    from corrkit.errors import CorrkitError
    from corrkit.inputs import read_input_text

    pairs = read_landmarks(paths[0], one_based=one_based)
    # corrkit-app has no --landmarks-one-based: its way is the question File > Load landmarks asks
    check_landmarks(pairs, source.n_file_vertices, target.n_file_vertices, path=paths[0], one_based=one_based,
                    one_based_option="File > Load landmarks once the pair is open (it asks to read it as 1-based)")
    try:
        names = parse_landmark_names(read_input_text(paths[0], "landmark file", LandmarkError))
    except CorrkitError:
        names = []
    if len(names) != len(pairs):
        names = []
    # a pair on a dropped piece would pin the kept vertex standing for it: left out, with a warning
    pairs, keep = drop_landmarks_on_removed_vertices(pairs, source, target, int(one_based), paths[0].name)
    names = [n for n, k in zip(names, keep, strict=True) if k] if names else names
    return pairs, names, []


def looks_one_based(path: str | os.PathLike, source, target) -> bool:
    """True when a pair text file refused as 0-based reads as 1-based: no index is 0, one reaches a
    mesh's vertex count, and none goes beyond it (a MATLAB export, for example)."""
    from corrkit.errors import CorrkitError
    from corrkit.landmarks import read_landmarks

    try:
        pairs = read_landmarks(path)
    except CorrkitError:
        return False
    if not len(pairs) or (pairs == 0).any():
        return False
    n = np.array([source.n_file_vertices, target.n_file_vertices])
    top = pairs.max(axis=0)
    return bool((top <= n).all() and (top == n).any())


def write_landmark_file(path: str | os.PathLike, pairs: np.ndarray, names: list[str], one_based: bool = False) -> Path:
    """Write the plain pair text file (``pairs`` 0-based file indices, written 1-based if ``one_based``;
    names as trailing comments)."""
    from corrkit.landmarks import write_landmarks

    return write_landmarks(path, pairs, names, one_based=one_based)


def is_pair_text(path: Path) -> bool:
    """True if a text file looks like landmark pairs (two integer columns) rather than a map."""
    from corrkit.errors import CorrkitError
    from corrkit.inputs import read_input_bytes

    try:
        text = read_input_bytes(path, "file").decode("utf-8", errors="replace")  # a regular file, size-capped
    except CorrkitError:
        return False
    for line in text.splitlines():
        body = line.split("#", 1)[0].replace(",", " ").split()
        if body:
            return len(body) == 2
    return False


def classify_drop(paths: list[Path]) -> dict[str, list[Path]]:
    """Sort dropped files into ``meshes`` (meshes and point clouds), ``landmarks``, ``maps``, ``vts`` and ``other``."""
    out: dict[str, list[Path]] = {"meshes": [], "landmarks": [], "maps": [], "vts": [], "other": []}
    for p in paths:
        ext = p.suffix.lower()
        if ext in SHAPE_EXTENSIONS:
            out["meshes"].append(p)
        elif ext == ".pp":
            out["landmarks"].append(p)
        elif ext == ".vts":
            out["vts"].append(p)
        elif ext in MAP_EXTENSIONS:
            out["maps"].append(p)
        elif ext == ".txt":
            (out["landmarks"] if is_pair_text(p) else out["maps"]).append(p)
        else:
            out["other"].append(p)
    return out


def sample_pair() -> tuple[Path, Path, Path | None, Path | None]:
    """``(source, target, ground truth or None, landmarks or None)`` of the bundled sample pair.

    Asks ``corrkit.samples.sample_pair()`` when the core provides it, else looks for
    ``samples/strip_source.off``, ``strip_target.off``, ``strip_gt.txt`` and
    ``strip_landmarks.txt`` beside the package.
    """
    try:
        from corrkit import samples as _samples  # type: ignore[attr-defined]
    except ImportError:
        _samples = None
    if _samples is not None and hasattr(_samples, "sample_pair"):
        try:
            found = _unpack_sample(_samples.sample_pair())
        except (TypeError, ValueError, OSError):
            found = None
        if found is not None:
            return found
    import corrkit

    root = Path(corrkit.__file__).resolve().parent.parent / "samples"
    src, tgt = root / "strip_source.off", root / "strip_target.off"
    gt, lm = root / "strip_gt.txt", root / "strip_landmarks.txt"
    if not (src.exists() and tgt.exists()):
        from corrkit.errors import ShapeError

        raise ShapeError("the bundled sample pair is missing", path=root, fix="Reinstall corrkit from the repository.")
    return src, tgt, gt if gt.exists() else None, lm if lm.exists() else None


def _unpack_sample(got) -> tuple[Path, Path, Path | None, Path | None] | None:
    def pick(obj, *names):
        for n in names:
            if isinstance(obj, dict) and obj.get(n) is not None:
                return obj[n]
            if not isinstance(obj, dict) and getattr(obj, n, None) is not None:
                return getattr(obj, n)
        return None

    def opt(p):
        return Path(p) if p and Path(p).exists() else None

    if isinstance(got, (tuple, list)) and len(got) >= 2:
        gt = got[2] if len(got) > 2 else None
        lm = got[3] if len(got) > 3 else None
        return Path(got[0]), Path(got[1]), opt(gt), opt(lm)
    s = pick(got, "source", "source_path")
    t = pick(got, "target", "target_path")
    if s is None or t is None:
        return None
    return Path(s), Path(t), opt(pick(got, "gt", "ground_truth", "gt_path")), opt(pick(got, "landmarks"))
