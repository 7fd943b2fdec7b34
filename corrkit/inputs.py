"""Reading input files safely: regular files only, and never more than a declared size.

A FIFO with no writer blocks a reader forever, ``/dev/zero`` never ends, and a mistaken path can
name a file of many gigabytes. Every reader of user files (meshes, landmark and ``.pp`` files,
maps and ground truth, sessions, autosaves, pair lists, the caches) opens through
:func:`read_input_bytes` or :func:`check_input_file`: the file is opened non-blocking (so a FIFO
never blocks), its type is checked on the opened descriptor (so a symlink to a device counts as
the device) and at most the limit is read.

Limits, in bytes, each overridable by an environment variable (a number with an optional
``K``/``M``/``G`` suffix, powers of 1024):

========  =====================  =========================
kind      default                environment variable
========  =====================  =========================
mesh      2 GiB                  ``CORRKIT_MAX_MESH_BYTES``
file      256 MiB                ``CORRKIT_MAX_FILE_BYTES`` (landmarks, maps, ground truth,
                                 sessions, autosaves, pair lists)
========  =====================  =========================
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from .errors import CorrkitError

#: kind -> (environment variable, default limit in bytes)
LIMITS = {
    "mesh": ("CORRKIT_MAX_MESH_BYTES", 2 << 30),
    "file": ("CORRKIT_MAX_FILE_BYTES", 256 << 20),
}
_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def parse_size(text: str) -> int:
    """``"512M"`` -> 536870912; raises ValueError for anything but a non-negative size."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)i?B?\s*", text, flags=re.IGNORECASE)
    if not m:
        raise ValueError(text)
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def size_limit(kind: str = "file") -> int:
    """The largest input of ``kind`` (``"mesh"`` or ``"file"``) read, in bytes (see :data:`LIMITS`)."""
    var, default = LIMITS[kind]
    raw = os.environ.get(var)
    if raw is None or not raw.strip():
        return default
    try:
        return parse_size(raw)
    except ValueError:
        raise CorrkitError(f"the environment variable {var}={raw!r} is not a size",
                           fix=f"Write a number of bytes with an optional K, M or G suffix, e.g. {var}=4G.") from None


def _human(n: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} bytes"  # pragma: no cover


def file_kind(mode: int) -> str:
    """What a ``st_mode`` is, in words (``"a named pipe (FIFO)"``, ...)."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def _open(path: Path, what: str, error: type[CorrkitError], kind: str) -> tuple[int, os.stat_result]:
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(f"{what} not found", path=path, fix="Check the path and spelling.") from None
    except IsADirectoryError:
        raise error(f"{what} is a folder, not a file", path=path, fix="Give a file.") from None
    except OSError as exc:
        raise error(f"{what} cannot be read ({exc.strerror or exc})", path=path,
                    fix="Check the file's permissions.") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(f"{what} is a folder, not a file", path=path, fix="Give a file.")
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{what} is {file_kind(st.st_mode)}, not a regular file", path=path,
                        fix="corrkit reads regular files only (a pipe or a device can block or never end); "
                        "save the data to a file first.")
        limit = size_limit(kind)
        if st.st_size > limit:
            var = LIMITS[kind][0]
            raise error(f"{what} is {_human(st.st_size)}, larger than the {_human(limit)} limit for "
                        f"{'meshes' if kind == 'mesh' else 'such files'}", path=path,
                        fix=f"If the file is right, raise the limit, e.g. {var}={-(-st.st_size // (1 << 30)) * 2}G.")
    except BaseException:
        os.close(fd)
        raise
    return fd, st


def check_input_file(path: str | os.PathLike, what: str = "file", error: type[CorrkitError] = CorrkitError,
                     kind: str = "file") -> os.stat_result:
    """Check that ``path`` is a readable regular file within the size limit (for other libraries' readers)."""
    fd, st = _open(Path(path), what, error, kind)
    os.close(fd)
    return st


def read_input_bytes(path: str | os.PathLike, what: str = "file", error: type[CorrkitError] = CorrkitError,
                     kind: str = "file") -> bytes:
    """The bytes of a regular file of at most :func:`size_limit` bytes; otherwise ``error`` naming it.

    ``what`` names the file in messages (``"landmark file"``); ``error`` is the
    :class:`~corrkit.errors.CorrkitError` subclass raised.
    """
    path = Path(path)
    fd, _ = _open(path, what, error, kind)
    limit = size_limit(kind)
    try:
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{what} cannot be read ({exc.strerror or exc})", path=path,
                    fix="Check the file and the disk.") from None
    if len(data) > limit:
        var = LIMITS[kind][0]
        raise error(f"{what} grew past the {_human(limit)} limit while it was read", path=path,
                    fix=f"Read a finished file, or raise the limit ({var}).")
    return data


def read_input_text(path: str | os.PathLike, what: str = "file", error: type[CorrkitError] = CorrkitError,
                    kind: str = "file") -> str:
    """:func:`read_input_bytes` decoded as UTF-8 (a byte-order mark is dropped)."""
    data = read_input_bytes(path, what, error, kind)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise error(f"{what} is not a UTF-8 text file", path=path,
                    fix="Give a plain text file (binary data or another encoding cannot be read).") from None
