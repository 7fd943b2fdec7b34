"""Allocator settings for numpy-heavy processes (glibc).

glibc returns freed buffers above its mmap threshold (128 KB at first, adapting up to 32 MB) to
the system, and trims the heap top beyond twice that, so a loop that allocates and frees
megabyte-sized temporaries faults every page of them in again on each iteration. Page faults can
be expensive, on virtual machines especially: a 5000 x 5000 sparse-by-(5000 x 100) product took
9.5 ms instead of 1.5 ms when its output came from fresh pages. Raising both thresholds keeps such
buffers in the heap for reuse; arrays larger than the mmap threshold are unaffected.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_applied = False


def tune_allocator(mmap_threshold: int = 64 << 20, trim_threshold: int = 256 << 20) -> bool:
    """Keep freed buffers below ``mmap_threshold`` bytes in the heap (glibc's mallopt); True if applied.

    The heap top is returned to the system only once ``trim_threshold`` bytes are free there.
    A no-op elsewhere than Linux with glibc. Meant for program entry points (the CLI, the app and
    the benchmarks), not for library imports: it changes the whole process.
    """
    global _applied
    if _applied:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others have no mallopt
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold)) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, int(trim_threshold)) == 1 and ok
    _applied = ok
    return ok
