"""Every file corrkit writes goes through here: atomic replacement, checked paths, protected inputs.

A write goes to a temporary file in the destination's own folder, named
``.<name>.corrkit-tmp-<pid>-<token><ext>``; it is flushed and fsync'ed, renamed over the destination
with :func:`os.replace` (atomic on POSIX and Windows), and the folder is fsync'ed so the rename
survives a power cut. Whatever goes wrong before the rename (a full disk, a file-size limit, an
exception, Ctrl-C or SIGTERM) removes the temporary file and leaves the previous file untouched.
A temporary file left by a process that was killed (``kill -9``, a crash, a power cut) is
recognised by its name and removed by the next write into that folder once its process is gone
(or after :data:`STALE_SECONDS`).

Three helpers wrap a whole run:

- :func:`output_transaction` defers the renames of every write inside it to its successful end,
  so the outputs of one run (map, C, session, exports) change together or not at all; SIGINT and
  SIGTERM arriving during the final renames are held until they are done.
- :func:`protected_inputs` refuses any write to a file that is one of the run's inputs (compared
  by inode: symlinks, ``./`` spellings and hard links all count).
- :func:`check_output_file` / :func:`check_output_folder` / :func:`check_room` check output paths
  before the work starts, with one-line errors naming the path, the problem and the fix.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import re
import secrets
import signal
import stat
import threading
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from .errors import CorrkitError

#: A temporary file older than this is stale even if a process with its PID exists (PID reuse).
STALE_SECONDS = 24 * 3600
_TAG = ".corrkit-tmp-"
_TEMP_RE = re.compile(r"^\..*\.corrkit-tmp-(?P<pid>\d+)-(?P<token>[0-9a-f]{8})(?:\.[^./]*)?$")


class OutputError(CorrkitError):
    """An output file cannot be written (bad path, no permission, full disk, would clobber an input)."""


# --------------------------------------------------------------------------------------------------
# Error messages


_FIXES = {
    errno.ENOSPC: ("the disk is full", "Free some space or write to another disk."),
    errno.EDQUOT: ("the disk quota is exceeded", "Free some space or write to another disk."),
    errno.EFBIG: ("the file is larger than the file-size limit (ulimit -f)",
                  "Raise the limit (ulimit -f unlimited) or write a smaller output."),
    errno.EROFS: ("the folder is on a read-only file system", "Write to another folder."),
    errno.EACCES: ("the folder is not writable (permission denied)", "Choose a folder you can write to."),
    errno.EPERM: ("the folder is not writable (operation not permitted)", "Choose a folder you can write to."),
    errno.ENOENT: ("the folder does not exist", "Create the folder first, or choose another one."),
    errno.ENOTDIR: ("a part of the path is a file, not a folder", "Check the path."),
    errno.EISDIR: ("it is a folder, not a file", "Give a file name."),
    errno.ENAMETOOLONG: ("the file name is too long", "Choose a shorter name."),
}


def os_error(exc: OSError, path: str | os.PathLike, what: str = "cannot write") -> OutputError:
    """An :class:`OutputError` naming ``path``, the problem of ``exc`` in words and the fix."""
    problem, fix = _FIXES.get(exc.errno or -1, (exc.strerror or str(exc), "Check the path and the disk."))
    return OutputError(f"{what}: {problem}", path=path, fix=fix)


# --------------------------------------------------------------------------------------------------
# Protected inputs and transactions (per thread: the app writes from worker threads)


_state = threading.local()


def _protected() -> list[tuple[str, Path]]:
    return getattr(_state, "protected", [])


def _pending() -> list[_Pending] | None:
    return getattr(_state, "pending", None)


@contextlib.contextmanager
def protected_inputs(inputs: dict[str, str | os.PathLike | None]) -> Iterator[None]:
    """Refuse writes to any of ``inputs`` (``{label: path}``, e.g. ``{"source mesh": path}``) inside the block."""
    before = _protected()
    _state.protected = before + [(label, Path(p)) for label, p in inputs.items() if p]
    try:
        yield
    finally:
        _state.protected = before


def clobbered_input(path: str | os.PathLike, inputs: Iterable[tuple[str, Path]] | None = None) -> str | None:
    """The label of the input file that ``path`` is (same inode), or None."""
    p = Path(path)
    if not p.exists():
        return None
    for label, inp in _protected() if inputs is None else inputs:
        try:
            if os.path.samefile(p, inp):
                return label
        except OSError:
            continue
    return None


def refuse_clobber(path: str | os.PathLike, option: str = "", inputs: dict[str, Any] | None = None) -> None:
    """Raise :class:`OutputError` if writing ``path`` would overwrite one of the inputs."""
    pairs = None if inputs is None else [(label, Path(p)) for label, p in inputs.items() if p]
    label = clobbered_input(path, pairs)
    if label is not None:
        where = f"{option} " if option else ""
        raise OutputError(f"{where}would overwrite the {label} (it is the same file)", path=path,
                          fix="Write the output to another file name.")


@contextlib.contextmanager
def output_transaction() -> Iterator[None]:
    """Defer the renames of every atomic write inside the block to its successful end (all or nothing).

    On an exception (including KeyboardInterrupt) every temporary file is removed and no
    destination changes. Nested blocks join the outermost one.
    """
    if _pending() is not None:
        yield
        return
    _state.pending = []
    try:
        yield
        pending = _state.pending
        with _signals_held():
            for item in pending:
                item.replace()
            for folder in {item.final.parent for item in pending}:
                _fsync_folder(folder)
    except BaseException:
        for item in _state.pending:
            item.discard()
        raise
    finally:
        _state.pending = None


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM (main thread only) during the block, then deliver them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: caught.append(signum))
        except (ValueError, OSError):
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in caught:
            handler = previous.get(signum)
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


# --------------------------------------------------------------------------------------------------
# Temporary files


def temp_name(final: Path) -> Path:
    """A fresh temporary path beside ``final`` (same extension, so format-guessing writers work)."""
    stem = final.name[:150]
    return final.with_name(f".{stem}{_TAG}{os.getpid()}-{secrets.token_hex(4)}{final.suffix}")


def is_temp_name(name: str) -> bool:
    """True for the name of a temporary file written by this module."""
    return bool(_TEMP_RE.match(name))


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def clean_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove temporary files of dead processes (or older than :data:`STALE_SECONDS`) in ``folder``."""
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name) if entry.name.startswith(".") and _TAG in entry.name else None
        if m is None:
            continue
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_SECONDS
            if old or not _pid_alive(int(m.group("pid"))):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _fsync(fd: int) -> None:
    os.fsync(fd)


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot fsync a folder; the rename is still atomic
        pass
    finally:
        os.close(fd)


def _destination(path: str | os.PathLike) -> Path:
    """The real file to replace: symlinks are followed, so a link keeps pointing at the new file."""
    p = Path(os.fspath(path))
    if not os.fspath(path):
        raise OutputError("the output path is empty", fix="Give a file name.")
    return Path(os.path.realpath(p))


class _Pending:
    """One temporary file waiting to replace its destination."""

    def __init__(self, final: Path, shown: str | os.PathLike):
        self.final, self.shown = final, shown
        self.tmp = temp_name(final)

    def open_fd(self) -> int:
        try:
            mode = stat.S_IMODE(os.stat(self.final).st_mode) if self.final.is_file() else 0o666
            fd = os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
            if mode != 0o666:
                os.fchmod(fd, mode)
            return fd
        except OSError as exc:
            raise os_error(exc, self.shown) from None

    def sync(self) -> None:
        """fsync a temporary file that another library wrote and closed."""
        fd = os.open(self.tmp, os.O_RDONLY)
        try:
            _fsync(fd)
        finally:
            os.close(fd)

    def replace(self) -> None:
        try:
            os.replace(self.tmp, self.final)
        except OSError as exc:
            self.discard()
            raise os_error(exc, self.shown) from None

    def discard(self) -> None:
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)


def _begin(path: str | os.PathLike) -> _Pending:
    final = _destination(path)
    if final.is_dir():
        raise OutputError("is a folder, not a file", path=path, fix="Give a file name inside it.")
    if final.exists() and not final.is_file():
        raise OutputError(f"is {_kind(final)}, not a regular file", path=path,
                          fix="Outputs are written as new files renamed into place; give a regular file path.")
    refuse_clobber(final)
    clean_stale_temps(final.parent)
    return _Pending(final, path)


def _finish(item: _Pending) -> None:
    """Rename now, or leave it to the enclosing transaction."""
    pending = _pending()
    if pending is not None:
        pending.append(item)
        return
    item.replace()
    _fsync_folder(item.final.parent)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", encoding: str = "utf-8",
                 newline: str | None = None) -> Iterator[IO[Any]]:
    """Open a temporary file for writing (``mode`` ``"w"`` or ``"wb"``) that replaces ``path`` on success.

    Raises :class:`OutputError` (path, problem, fix) for every OS failure; any exception inside
    the block removes the temporary file and leaves ``path`` as it was.
    """
    if mode not in ("w", "wb"):
        raise ValueError("mode must be 'w' or 'wb'")
    item = _begin(path)
    fd = item.open_fd()
    try:
        raw = os.fdopen(fd, "wb")
    except BaseException:
        os.close(fd)
        item.discard()
        raise
    try:
        with raw:
            fh: IO[Any] = raw if mode == "wb" else io.TextIOWrapper(raw, encoding=encoding, newline=newline)
            try:
                yield fh
                fh.flush()
                _fsync(raw.fileno())
            finally:
                if fh is not raw:
                    fh.detach()
        _finish(item)
    except OSError as exc:
        item.discard()
        raise os_error(exc, path) from None
    except BaseException:
        item.discard()
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path for writers that need a file name (pymeshlab, matplotlib, Qt), renamed into place.

    The temporary path keeps ``path``'s extension. The block must create the file; a block that
    does not (a writer that failed silently) raises :class:`OutputError`.
    """
    item = _begin(path)
    fd = item.open_fd()  # reserve the name (O_EXCL), then let the writer replace it
    os.close(fd)
    try:
        yield item.tmp
        if not item.tmp.is_file() or item.tmp.stat().st_size == 0:
            raise OutputError("the writer produced no data", path=path, fix="Check the disk and try again.")
        item.sync()
        _finish(item)
    except OSError as exc:
        item.discard()
        raise os_error(exc, path) from None
    except BaseException:
        item.discard()
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` atomically to ``path``."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` atomically to ``path``."""
    with atomic_write(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def save_npy(path: str | os.PathLike, array: Any) -> Path:
    """``np.save`` atomically (no pickles)."""
    import numpy as np

    with atomic_write(path, "wb") as fh:
        np.save(fh, np.asarray(array), allow_pickle=False)
    return Path(path)


def save_txt(path: str | os.PathLike, array: Any, **kwargs: Any) -> Path:
    """``np.savetxt`` atomically (same keyword arguments)."""
    import numpy as np

    with atomic_write(path, "wb") as fh:
        np.savetxt(fh, array, **kwargs)
    return Path(path)


def make_folder(path: str | os.PathLike, option: str = "") -> Path:
    """Create folder ``path`` (and its parents) or raise :class:`OutputError` naming it."""
    check_output_folder(path, option, probe=False)
    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(exc, folder, "cannot create the folder") from None
    return folder


# --------------------------------------------------------------------------------------------------
# Checks before the work starts


def _kind(p: Path) -> str:
    """What ``p`` is, in words (``"a character device"``, ...)."""
    from .inputs import file_kind

    try:
        mode = os.stat(p).st_mode
    except OSError:
        return "unreadable"
    return "a regular file" if stat.S_ISREG(mode) else file_kind(mode)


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
