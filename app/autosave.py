"""Autosave of landmarks and view state, one JSON file per shape pair (Qt-free).

Where: ``$CORRKIT_AUTOSAVE_DIR`` if set, else ``$XDG_STATE_HOME/corrkit/autosave`` (default
``~/.local/state/corrkit/autosave``). The file is named after both meshes plus a hash of their
absolute paths, e.g. ``tr_reg_000--tr_reg_001-3f9a1c2b4d5e.json``. It is kept in a user directory
rather than beside the meshes because dataset folders are often read-only or shared, and one mesh
can belong to several pairs.

What: the current landmarks and the last saved ones (so a restart knows whether there are unsaved
edits), the landmark file they were saved to, both cameras, camera linking, wireframe, shading and
colour mode. Writes are atomic (temporary file + rename), so a crash mid-write leaves the previous
autosave intact.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path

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


def write_autosave(path: Path, data: dict) -> None:
    """Write ``data`` atomically as JSON (adds version and time stamp)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(data, version=VERSION, saved_at=time.strftime("%Y-%m-%d %H:%M:%S"))
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(payload, f, indent=1)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_autosave(path: Path) -> dict | None:
    """The autosave data, or None if missing, unreadable or of another version."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("version") != VERSION:
        return None
    return data
