"""Autosave of landmarks and view state, one JSON file per shape pair (Qt-free).

Where: ``$CORRKIT_AUTOSAVE_DIR`` if set, else ``$XDG_STATE_HOME/corrkit/autosave`` (default
``~/.local/state/corrkit/autosave``). The file is named after both meshes plus a hash of their
absolute paths, e.g. ``tr_reg_000--tr_reg_001-3f9a1c2b4d5e.json``. It is kept in a user directory
rather than beside the meshes because dataset folders are often read-only or shared, and one mesh
can belong to several pairs.

What: the current landmarks and the last saved ones (so a restart knows whether there are unsaved
edits), the landmark file they were saved to, both cameras, camera linking, wireframe, shading and
colour mode. Writes are atomic (:mod:`corrkit.atomicio`), so a crash mid-write leaves the previous
autosave intact; a damaged autosave is checked field by field on reading, kept aside and replaced
by a fresh start (:class:`AutosaveDamaged`), never an error dialog.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from corrkit.errors import CorrkitError

VERSION = 1


def autosave_dir() -> Path:
    """Directory holding the autosave files (not created here)."""
    root = os.environ.get("CORRKIT_AUTOSAVE_DIR")
    if root:
        return Path(root)
    state = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
    return Path(state) / "corrkit" / "autosave"


def autosave_path(source_path: str | os.PathLike, target_path: str | os.PathLike) -> Path:
    """Autosave file of the pair (source, target); the order matters."""
    s, t = Path(source_path).resolve(), Path(target_path).resolve()
    digest = hashlib.sha1(f"{s}\n{t}".encode()).hexdigest()[:12]
    return autosave_dir() / f"{s.stem}--{t.stem}-{digest}.json"


class AutosaveDamaged(CorrkitError):
    """An autosave file could not be used; it was moved aside (:attr:`kept`) and the pair starts fresh."""

    def __init__(self, problem: str, path: Path, kept: Path | None):
        self.kept = kept
        where = f" It was kept as {kept}." if kept else ""
        super().__init__(f"the autosave is damaged ({problem}); starting without it", path=path,
                         fix=f"Landmarks and views start fresh.{where}")


def write_autosave(path: Path, data: dict) -> None:
    """Write ``data`` atomically as JSON (adds version and time stamp); see :mod:`corrkit.atomicio`."""
    from corrkit.atomicio import write_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(data, version=VERSION, saved_at=time.strftime("%Y-%m-%d %H:%M:%S"))
    write_text(path, json.dumps(payload, indent=1, allow_nan=False))


def read_autosave(path: Path) -> dict | None:
    """The checked autosave data, or None if there is none (or it is of another version).

    A file that exists but cannot be used (not JSON, too deep, a field of the wrong type, a
    non-finite camera, a landmark index that is not an integer, ...) is renamed to
    ``<name>.broken-<time>.json`` beside it and :class:`AutosaveDamaged` is raised, so the caller
    warns and starts fresh without losing the file.
    """
    from corrkit.errors import CorrkitError as _Error
    from corrkit.inputs import read_input_bytes
    from corrkit.jsoncheck import JsonReader

    path = Path(path)
    if not path.exists():
        return None
    read = JsonReader(path)
    try:
        data = read.parse(read_input_bytes(path, "autosave file"))
        if isinstance(data, dict) and isinstance(data.get("version"), int) and data["version"] != VERSION:
            return None  # another corrkit's format: not ours to judge
        if isinstance(data, dict):
            read.integer(data.get("version"), "version")
        return _checked(read, data)
    except _Error as exc:
        raise AutosaveDamaged(exc.problem, path, keep_aside(path)) from None


def keep_aside(path: Path, why: str = "broken") -> Path | None:
    """Rename an autosave (``<stem>.<why>-<time><suffix>``) so the next write does not replace it;
    None if that fails."""
    kept = path.with_name(f"{path.stem}.{why}-{time.strftime('%Y%m%d-%H%M%S')}{path.suffix}")
    try:
        os.replace(path, kept)
    except OSError:
        return None
    return kept


def _checked(read, data) -> dict:
    """``data`` with every field the window uses checked (types, finite numbers, index ranges)."""
    import numpy as np

    from corrkit.jsoncheck import MAX_INDEX

    data = read.obj(data, "the document")
    for key in ("source", "target"):
        read.string(data.get(key), key, optional=True)
    for key in ("n_source_file_vertices", "n_target_file_vertices"):
        read.integer(data.get(key), key, 0, MAX_INDEX)
    for key in ("landmarks", "saved_landmarks"):
        for i, lm in enumerate(read.sequence(data.get(key, []), key)):
            lm = read.obj(lm, f"{key}[{i}]")
            for field in ("source", "target", "uid"):
                read.integer(lm.get(field), f"{key}[{i}].{field}", -MAX_INDEX, MAX_INDEX)
            read.string(lm.get("name", ""), f"{key}[{i}].name")
    read.boolean(data.get("dirty", False), "dirty")
    read.string(data.get("landmark_path"), "landmark_path", optional=True)
    read.boolean(data.get("landmark_one_based", False), "landmark_one_based")
    read.string(data.get("saved_at", "?"), "saved_at")
    view = read.obj(data.get("view", {}), "view")
    for i, cam in enumerate(read.sequence(view.get("cameras", []), "view.cameras")):
        cam = read.obj(cam, f"view.cameras[{i}]")
        R = read.matrix(cam.get("R"), f"view.cameras[{i}].R", (3, 3))
        if abs(float(np.linalg.det(R))) < 1e-6:
            raise read.fail(f"view.cameras[{i}].R is not a rotation")
        read.matrix([cam.get("offset")], f"view.cameras[{i}].offset", (1, 3))
        if not read.number(cam.get("distance"), f"view.cameras[{i}].distance") > 0:
            raise read.fail(f"view.cameras[{i}].distance is not positive")
    for key in ("linked", "wireframe", "shaded", "landmark_mode"):
        if key in view:
            read.boolean(view[key], f"view.{key}")
    read.string(view.get("color_mode", "correspondence"), "view.color_mode")
    return data
