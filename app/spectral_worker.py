"""Eigenbases computed in a child process, so that the UI thread is never blocked.

Measured here (SciPy 1.17): ``scipy.sparse.linalg.eigsh`` in shift-invert mode holds the GIL for
its whole run, about 2 s per shape at 1-2k vertices, so a worker *thread* computing an eigenbasis
freezes the window for that long. :func:`ensure_eigenbases` therefore runs the solver in a child
Python process (``Shape.load(path).eigenbasis(k)``, which writes corrkit's eigenbasis disk cache)
and then loads the result from the cache in this process. When the cache is disabled
(``CORRKIT_NO_CACHE=1``), a shape has no file, or the child fails, the caller's in-process solve
takes over, exactly as before.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable, Sequence

from corrkit.errors import CancelledError

_CHILD = (
    "import sys\n"
    "from corrkit.shape import Shape\n"
    "k = int(sys.argv[1])\n"
    "for p in sys.argv[2:]:\n"
    "    s = Shape.load(p)\n"
    "    s.eigenbasis(k)\n"
    "    print(s.content_key, flush=True)\n"
)


def needs_eigenbasis(shape, k: int) -> bool:
    """True when ``shape`` has fewer than ``k`` eigenpairs in memory and none in the disk cache."""
    from corrkit.spectral import load_cached

    k = int(min(k, shape.n_vertices))
    if shape.eigenpairs_in_memory >= k:
        return False
    return load_cached(shape.content_key, k, shape.n_vertices, shape.mass) is None


def ensure_eigenbases(shapes: Sequence, k: int, cancelled: Callable[[], bool] = lambda: False,
                      timeout: float = 1800.0) -> list[str]:
    """Compute the missing eigenbases of ``shapes`` (``k`` pairs) in a child process, then load them.

    Returns the content keys the child computed (empty when nothing was needed or possible).
    Raises :class:`CancelledError` (killing the child) when ``cancelled()`` becomes true.
    """
    from corrkit.spectral import cache_dir

    if k < 1 or cache_dir() is None:
        return []
    todo = [s for s in shapes if s.path is not None and needs_eigenbasis(s, k)]
    if not todo:
        return []
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(int(k)), *[str(s.path) for s in todo]],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    deadline = time.monotonic() + timeout
    try:
        while proc.poll() is None:
            if cancelled():
                raise CancelledError()
            if time.monotonic() > deadline:
                return []
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    keys = (proc.stdout.read() if proc.stdout else "").split()
    for s in todo:
        if s.content_key in keys:
            s.eigenbasis(k)  # now a disk-cache read
    return keys
