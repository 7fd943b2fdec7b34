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

    @contextlib.contextmanager
    def removed_on_failure(self) -> Iterator[None]:
        """Any exception in the block removes the temporary file (``path`` stays as it was); an OS
        failure is raised as :class:`OutputError`."""
        try:
            yield
        except OSError as exc:
            self.discard()
            raise os_error(exc, self.shown) from None
        except BaseException:
            self.discard()
            raise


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
    with item.removed_on_failure():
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


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path for writers that need a file name (pymeshlab, matplotlib, Qt), renamed into place.

    The temporary path keeps ``path``'s extension. The block must create the file; a block that
    does not (a writer that failed silently) raises :class:`OutputError`.
    """
    item = _begin(path)
    fd = item.open_fd()  # reserve the name (O_EXCL), then let the writer replace it
    os.close(fd)
    with item.removed_on_failure():
        yield item.tmp
        if not item.tmp.is_file() or item.tmp.stat().st_size == 0:
            raise OutputError("the writer produced no data", path=path, fix="Check the disk and try again.")
        item.sync()
        _finish(item)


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



def _kind(p: Path) -> str:
    """What ``p`` is, in words (``"a character device"``, ...)."""
    from .inputs import file_kind

    try:
        mode = os.stat(p).st_mode
    except OSError:
        return "unreadable"
    return "a regular file" if stat.S_ISREG(mode) else file_kind(mode)


# The checks before the work starts live in output_checks; they are part of this module's API.
from .output_checks import (  # noqa: E402  (after the names output_checks imports from here)
    check_output_file,
    check_output_folder,
    check_room,
    file_size_limit,
    make_folder,
)

__all__ = [
    "STALE_SECONDS", "OutputError", "atomic_path", "atomic_write", "check_output_file", "check_output_folder",
    "check_room", "clean_stale_temps", "clobbered_input", "file_size_limit", "is_temp_name", "make_folder",
    "os_error", "output_transaction", "protected_inputs", "refuse_clobber", "save_npy", "save_txt", "temp_name",
    "write_bytes", "write_text",
]
