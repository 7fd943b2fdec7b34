"""Session files: a matching result saved as JSON, referring to its mesh files by path and hash.

A session holds both mesh files' paths (absolute and relative to the session) with their SHA-256,
the landmarks and the map in the files' own vertex order (0-based; ``-1`` for a target vertex
without a counterpart), ``C``, the initialiser and refiner with their parameters, and the metrics of
every step. :func:`write_session` writes it atomically; :func:`read_session` checks every field
and both hashes and names what is wrong; :func:`bundle_from_session` loads the meshes again.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import CorrkitError

if TYPE_CHECKING:
    from .export import MatchBundle

SESSION_FORMAT = "corrkit-session"
#: 2 (round 14): ``ground_truth`` lists its files (one map, or the source's and the target's ``.vts``);
#: version 1 held one ``path``. Both are read; a session is written as version 1 unless it holds two
#: ``.vts`` files, so corrkit before round 14 still opens it.
SESSION_VERSION = 2
#: Most ground-truth files a session lists (a map file, or two ``.vts`` files).
MAX_GROUND_TRUTH_FILES = 2


class SessionError(CorrkitError):
    """A session file cannot be read or no longer matches its mesh files."""


class SessionWarning(UserWarning):
    """A session was written without part of what it was given (a ground-truth file that is gone)."""


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    if isinstance(v, Path):
        return str(v)
    return v


def _mesh_entry(shape, session_dir: Path) -> dict[str, Any]:
    if shape.path is None:
        raise SessionError(f"shape {shape.name!r} has no file", fix="Sessions refer to mesh files; load it from one.")
    p = Path(shape.path).resolve()
    try:
        rel = os.path.relpath(p, session_dir.resolve())
    except ValueError:  # another drive (Windows)
        rel = None
    return {"path": str(p), "relative_path": rel, "sha256": file_sha256(p), "size": p.stat().st_size,
            "n_file_vertices": int(shape.n_file_vertices)}


def session_dict(result: MatchBundle, session_path: str | os.PathLike) -> dict[str, Any]:
    """The JSON content of a session file for ``result`` (see :func:`write_session`).

    A ground-truth file that no longer exists: the session holds no ground truth, the rest as given,
    and a :class:`SessionWarning` says so."""
    from . import __version__

    session_dir = Path(session_path).parent
    gt, version = None, 1
    files = [Path(g) for g in result.ground_truth]
    gone = [g for g in files if not g.is_file()]
    if gone:  # both .vts files or neither: one alone is no ground truth; the rest is saved all the same
        warnings.warn(f"the session is saved without its ground truth: {', '.join(str(g) for g in gone)} "
                      f"no longer exist{'s' if len(gone) == 1 else ''} (moved or deleted since it was loaded); "
                      "load the ground truth again and save the session again to keep it.",
                      SessionWarning, stacklevel=3)
    elif files:
        entries = [{"path": str(g.resolve()), "sha256": file_sha256(g)} for g in files]
        if len(entries) == 1:  # one map file: version 1 holds it, so older corrkit still opens the session
            gt = entries[0]
        else:
            gt, version = {"files": entries, "order": "the source's and then the target's .vts file"}, 2
    names = result.unique_landmark_names() if len(result.landmarks) else []
    data: dict[str, Any] = {
        "format": SESSION_FORMAT,
        "version": version,  # the oldest that holds this session (SESSION_VERSION is the newest read)
        "corrkit_version": __version__,
        "saved_at": _dt.datetime.now().isoformat(timespec="seconds"),
        "source": _mesh_entry(result.source, session_dir),
        "target": _mesh_entry(result.target, session_dir),
        "keep_largest_component": bool(result.keep_largest_component),
        "min_component": None if result.min_component is None else float(result.min_component),
        "ground_truth": gt,
        "landmarks": {"index_base": 0, "order": "mesh files' vertex order",
                      "pairs": result.landmarks.tolist(), "names": names},
        "initialiser": {"name": result.initialiser, "params": _jsonable(result.init_params)},
        "refiner": {"name": result.refiner, "params": _jsonable(result.refine_params)},
        "map": None,
        "fmap": None,
        "metrics": _jsonable(list(result.metrics)),
    }
    if result.cloud_normals is not None and (result.source.is_point_cloud or result.target.is_point_cloud):
        data["cloud_normals"] = result.cloud_normals  # only clouds use it; mesh sessions stay as they were
    if result.p2p is not None:
        data["map"] = {"direction": f"{result.target.name} -> {result.source.name}", "index_base": 0,
                       "order": "one entry per target file vertex: its source file vertex (-1: none)",
                       "p2p": result.p2p_file().tolist()}
    if result.C is not None:
        C = np.asarray(result.C, dtype=np.float64)
        data["fmap"] = {"shape": list(C.shape), "C": C.tolist(),
                        "meaning": "rows = target basis, columns = source basis"}
    return data


def write_session(path: str | os.PathLike, result: MatchBundle) -> Path:
    """Write a session file: mesh paths with SHA-256 of their bytes, landmarks, plugin names and
    parameters, the final map (file order, 0-based), ``C``, per-step metrics and the corrkit version."""
    from .atomicio import write_text

    path = Path(path)
    data = session_dict(result, path)
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
    return path


@dataclass
class SessionData:
    """A session file's content, checked: mesh paths resolved and their hashes verified."""

    path: Path
    source: Path
    target: Path
    ground_truth: tuple[Path, ...]  # one map file, or the source's and the target's .vts; () without
    landmarks: np.ndarray  # (l, 2) 0-based file indices
    landmark_names: list[str]
    initialiser: str
    init_params: dict[str, Any]
    refiner: str
    refine_params: dict[str, Any]
    p2p_file: np.ndarray | None  # target file order, 0-based source file indices
    C: np.ndarray | None
    metrics: list[dict[str, Any]]
    corrkit_version: str
    keep_largest_component: bool = False
    notes: list[str] = field(default_factory=list)
    min_component: float | None = None  # None: the default (sessions before round 12 hold none)
    cloud_normals: str | None = None  # None: not recorded (mesh pairs, sessions before round 17)


def _resolve_mesh(entry: Mapping[str, Any], session_path: Path, side: str, read) -> Path:
    entry = read.obj(entry, side)
    candidates = []
    if read.string(entry.get("path"), f"{side}.path", optional=True):
        candidates.append(Path(entry["path"]))
    if read.string(entry.get("relative_path"), f"{side}.relative_path", optional=True):
        candidates.append((session_path.parent / entry["relative_path"]).resolve())
    if not candidates:
        raise read.fail(f"{side} has no mesh path")
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        shown = candidates[0]
        raise SessionError(f"the {side} mesh {shown} of this session was not found", path=session_path,
                           fix="Put the mesh back at that path (or beside the session file as it was saved).")
    digest = read.string(entry.get("sha256"), f"{side}.sha256", optional=True)
    if digest and file_sha256(found) != digest:
        raise SessionError(
            f"the {side} mesh file {found} changed since the session was saved (SHA-256 now "
            f"{file_sha256(found)[:12]}…, saved {str(digest)[:12]}…); the saved map and landmarks refer to its "
            "old vertices",
            path=session_path,
            fix="Restore the original mesh file, or open the new meshes and run the matching again.",
        )
    return found


#: Largest functional map a session may hold (rows and columns).
MAX_SESSION_FMAP = 2000
#: Bound on the run and step numbers of metric rows.
MAX_METRIC_INT = 10**9


def read_session(path: str | os.PathLike) -> SessionData:
    """Read and check a session file; raises :class:`SessionError` with the problem and the fix
    (unreadable file, wrong format, a field of the wrong type or range, missing mesh, mesh file
    changed since saving). Every field is checked (:class:`corrkit.jsoncheck.JsonReader`)."""
    from .inputs import read_input_bytes
    from .jsoncheck import JsonReader, type_name

    path = Path(path)
    read = JsonReader(path, SessionError, fix="Export the session again.")
    data = read.parse(read_input_bytes(path, "session file", SessionError))
    if not isinstance(data, dict) or data.get("format") != SESSION_FORMAT:
        got = "JSON null" if data is None else type_name(data)
        raise SessionError(f"is not a corrkit session file ({got} without \"format\": \"corrkit-session\")",
                           path=path, fix="Open a file written by Export > Session or 'corrkit match --session'.")
    version = read.integer(data.get("version"), "version", low=1)
    corrkit_version = str(read.scalar(data.get("corrkit_version", "?"), "corrkit_version"))
    if version > SESSION_VERSION:
        raise SessionError(f"was written by a newer corrkit (session version {version})", path=path,
                           fix=f"Update corrkit (it was saved by corrkit {corrkit_version}).")
    source = _resolve_mesh(data.get("source"), path, "source", read)
    target = _resolve_mesh(data.get("target"), path, "target", read)
    notes: list[str] = []
    gt = _ground_truth_files(data.get("ground_truth"), read, notes)
    lm = read.obj(data.get("landmarks"), "landmarks", optional=True) or {}
    base = read.integer(lm.get("index_base", 0), "landmarks.index_base", 0, 1)
    pairs = read.indices(lm.get("pairs", []), "landmarks.pairs", width=2) - base
    names = [read.string(n, f"landmarks.names[{i}]")
             for i, n in enumerate(read.sequence(lm.get("names", []), "landmarks.names"))]
    if len(names) > len(pairs):
        raise read.fail(f"landmarks.names has {len(names)} names for {len(pairs)} pairs")
    m = read.obj(data.get("map"), "map", optional=True)
    p2p = None
    if m:
        raw = read.indices(m.get("p2p"), "map.p2p")  # -1: no counterpart, in either base
        p2p = np.where(raw == -1, -1, raw - read.integer(m.get("index_base", 0), "map.index_base", 0, 1))
    f = read.obj(data.get("fmap"), "fmap", optional=True)
    C = None
    if f:
        shape = read.indices(f.get("shape"), "fmap.shape")
        if len(shape) != 2 or shape.min() < 1 or shape.max() > MAX_SESSION_FMAP:
            raise read.fail(f"fmap.shape is {shape.tolist()[:4]}, not two sizes in [1, {MAX_SESSION_FMAP}]")
        C = read.matrix(f.get("C"), "fmap.C", (int(shape[0]), int(shape[1])))
    metrics = []
    for i, row in enumerate(read.sequence(data.get("metrics", []), "metrics")):
        row = read.scalars(row, f"metrics[{i}]")
        for key in ("run", "step"):
            read.integer(row.get(key), f"metrics[{i}].{key}", -MAX_METRIC_INT, MAX_METRIC_INT)
        metrics.append({k: (float("nan") if v is None else v) for k, v in row.items()})
    init = read.obj(data.get("initialiser", {}), "initialiser")
    ref = read.obj(data.get("refiner", {}), "refiner")
    return SessionData(
        path=path, source=source, target=target, ground_truth=gt, landmarks=pairs, landmark_names=names,
        initialiser=read.string(init.get("name", "fmap"), "initialiser.name"),
        init_params=read.scalars(init.get("params", {}), "initialiser.params"),
        refiner=read.string(ref.get("name", ""), "refiner.name"),
        refine_params=read.scalars(ref.get("params", {}), "refiner.params"),
        p2p_file=p2p, C=C, metrics=metrics, corrkit_version=corrkit_version,
        keep_largest_component=read.boolean(data.get("keep_largest_component", False), "keep_largest_component"),
        notes=notes, min_component=_min_component(data.get("min_component"), read),
        cloud_normals=_cloud_normals(data.get("cloud_normals"), read),
    )


def _ground_truth_files(value: Any, read, notes: list[str]) -> tuple[Path, ...]:
    """The session's ground-truth files, each found and unchanged, else none (with a note).

    Version 2 lists ``files`` (``path`` and ``sha256`` each); version 1 held one ``path`` and ``sha256``.
    """
    g = read.obj(value, "ground_truth", optional=True)
    if not g:
        return ()
    if "files" in g:
        items = read.sequence(g.get("files"), "ground_truth.files")
        if not 1 <= len(items) <= MAX_GROUND_TRUTH_FILES:
            raise read.fail(f"ground_truth.files lists {len(items)} files, not 1 (a map) or 2 (.vts files)")
        entries = [(read.obj(item, f"ground_truth.files[{i}]"), f"ground_truth.files[{i}]")
                   for i, item in enumerate(items)]
    else:
        entries = [(g, "ground_truth")]
    found = []
    for entry, where in entries:
        if not read.string(entry.get("path"), f"{where}.path", optional=True):
            return ()
        gp = Path(entry["path"])
        digest = read.string(entry.get("sha256"), f"{where}.sha256", optional=True)
        if not gp.is_file():
            notes.append(f"ground truth {gp} not found; not loaded")
            return ()
        if digest and file_sha256(gp) != digest:
            notes.append(f"ground truth {gp} changed since the session was saved; not loaded")
            return ()
        found.append(gp)
    return tuple(found)


def _min_component(value: Any, read) -> float | None:
    """The session's ``min_component`` (None when absent), checked to lie in [0, 1]."""
    if value is None:
        return None
    number = read.number(value, "min_component")
    if not 0 <= number <= 1:
        raise read.fail(f"min_component is {number}, not a fraction in [0, 1]")
    return number


def _cloud_normals(value: Any, read) -> str | None:
    """The session's ``cloud_normals`` setting, checked; None where it has none."""
    from .cloud_normals import CLOUD_NORMALS

    if value is None:
        return None
    name = read.string(value, "cloud_normals")
    if name not in CLOUD_NORMALS:
        raise read.fail(f"cloud_normals is {name!r}, not one of {', '.join(CLOUD_NORMALS)}")
    return name


def bundle_from_session(session: SessionData) -> MatchBundle:
    """Load the session's meshes and rebuild its :class:`MatchBundle` (map and landmarks checked)."""
    from .export import MatchBundle
    from .landmarks import check_landmarks
    from .mapio import p2p_from_file_order
    from .shape import Shape

    kw = {"keep_largest_component": session.keep_largest_component, "min_component": session.min_component}
    source, target = Shape.load(session.source, **kw), Shape.load(session.target, **kw)
    check_landmarks(session.landmarks, source.n_file_vertices, target.n_file_vertices, path=session.path)
    p2p = None
    if session.p2p_file is not None:
        if len(session.p2p_file) != target.n_file_vertices or (
            len(session.p2p_file) and (session.p2p_file.min() < -1 or session.p2p_file.max() >= source.n_file_vertices)
        ):
            raise SessionError("its map does not fit the meshes", path=session.path, fix="Export the session again.")
        p2p = p2p_from_file_order(session.p2p_file, source, target)
    return MatchBundle(
        source, target, p2p, session.C, session.landmarks, list(session.landmark_names), session.initialiser,
        dict(session.init_params), session.refiner, dict(session.refine_params), list(session.metrics),
        ground_truth=session.ground_truth, keep_largest_component=session.keep_largest_component,
        min_component=session.min_component, cloud_normals=session.cloud_normals,
    )
