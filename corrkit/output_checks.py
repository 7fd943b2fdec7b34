"""Checks of output paths before any work starts, with one-line errors naming the path, the problem and the fix.

Re-exported by :mod:`corrkit.atomicio`, which owns the writes themselves: an empty path, a folder
given as a file (or the reverse), a device or FIFO, a missing folder, a folder that cannot be
written now (permissions, read-only or full disk), and outputs that cannot fit (free space, the
``ulimit -f`` file-size limit) are all refused before the first step of a run.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

from .atomicio import _TAG, OutputError, _destination, _fsync, _kind, os_error


def make_folder(path: str | os.PathLike, option: str = "") -> Path:
    """Create folder ``path`` (and its parents) or raise :class:`OutputError` naming it."""
    check_output_folder(path, option, probe=False)
    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(exc, folder, "cannot create the folder") from None
    return folder


def _existing_ancestor(p: Path, option: str, shown: str | os.PathLike) -> Path:
    """The deepest existing ancestor of ``p``, which must be a folder."""
    missing = []
    cur = p
    while not os.path.lexists(cur):
        missing.append(cur)
        if cur.parent == cur:
            break
        cur = cur.parent
    if not cur.is_dir():
        where = f"{option}: " if option else ""
        raise OutputError(f"{where}{cur} is {_kind(cur)}, not a folder", path=shown,
                          fix="Check the path: a part of it that should be a folder is a file.")
    return cur


def _probe(folder: Path, shown: str | os.PathLike, option: str) -> None:
    """Create, write and remove a tiny temporary file in ``folder``: proves it is writable now."""
    probe = folder / f".probe{_TAG}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.write(fd, b"\0")
            _fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        err = os_error(exc, shown, f"{option} cannot be written" if option else "cannot be written")
        raise err from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(probe)


def check_output_file(path: str | os.PathLike | None, option: str = "", probe: bool = True) -> Path | None:
    """Check, before any work, that ``path`` can be written as a file; returns its real path.

    Refused with :class:`OutputError`: an empty path, a folder, an existing non-regular file (a
    device such as ``/dev/full``, a FIFO), a missing folder, a parent that is a file, and a folder
    where a small probe file cannot be written (permissions, read-only or full disk).
    """
    if path is None:
        return None
    shown = os.fspath(path)
    if not shown.strip():
        raise OutputError(f"{option or 'the output path'} is an empty string",
                          fix=f"Give a file name{f', e.g. {option} map.txt' if option else ''}.")
    final = _destination(path)
    where = f"{option} " if option else ""
    if final.is_dir():
        raise OutputError(f"{where}is a folder, not a file", path=shown,
                          fix=f"Give a file name inside it, e.g. {Path(shown) / 'map.txt'}.")
    if os.path.lexists(final) and not final.is_file():
        raise OutputError(f"{where}is {_kind(final)}, not a regular file", path=shown,
                          fix="Outputs are written as new files renamed into place; give a regular file path.")
    parent = final.parent
    if not parent.is_dir():
        anc = _existing_ancestor(parent, option, shown)
        raise OutputError(f"{where}cannot be written: the folder {parent} does not exist", path=shown,
                          fix=f"Create it first (mkdir -p {parent}) or choose another folder"
                          + ("." if anc == parent.parent else f" ({anc} exists)."))
    if probe:
        _probe(parent, shown, option)
    return final


def check_output_folder(path: str | os.PathLike | None, option: str = "", probe: bool = True) -> Path | None:
    """Check, before any work, that ``path`` is (or can be created as) a writable folder."""
    if path is None:
        return None
    shown = os.fspath(path)
    if not shown.strip():
        raise OutputError(f"{option or 'the output folder'} is an empty string", fix="Give a folder name.")
    p = Path(os.path.realpath(shown))
    where = f"{option} " if option else ""
    if os.path.lexists(p) and not p.is_dir():
        raise OutputError(f"{where}is {_kind(p)}, not a folder", path=shown,
                          fix="Give a folder (it is created if missing).")
    folder = p if p.is_dir() else _existing_ancestor(p, option, shown)
    if probe:
        _probe(folder, shown, option)
    return p


def check_room(estimates: dict[str | os.PathLike, int], option: str = "") -> None:
    """Refuse, before the work, outputs that cannot fit: free disk space and the file-size limit.

    ``estimates`` maps output paths to their expected sizes in bytes.
    """
    soft = file_size_limit()
    by_folder: dict[Path, int] = {}
    for path, size in estimates.items():
        if soft is not None and size > soft:
            raise OutputError(f"{option + ' ' if option else ''}needs about {size} bytes, but the file-size limit "
                              f"(ulimit -f) is {soft} bytes", path=path,
                              fix="Raise the limit (ulimit -f unlimited) or write a smaller output.")
        folder = Path(os.path.realpath(path)).parent
        by_folder[folder] = by_folder.get(folder, 0) + int(size)
    for folder, need in by_folder.items():
        probe_at = folder if folder.is_dir() else _existing_ancestor(folder, option, folder)
        try:
            st = os.statvfs(probe_at)
        except (OSError, AttributeError):
            continue
        free = st.f_bavail * st.f_frsize
        if need > free:
            raise OutputError(f"the outputs need about {_mb(need)}, but only {_mb(free)} are free on its disk",
                              path=folder, fix="Free some space or write to another disk.")


def file_size_limit() -> int | None:
    """The soft file-size limit of this process in bytes (``ulimit -f``), or None when unlimited."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    except (ImportError, OSError, ValueError):
        return None
    return None if soft in (-1, resource.RLIM_INFINITY) else int(soft)


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n} bytes"
