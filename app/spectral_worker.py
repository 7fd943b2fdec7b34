"""Eigenbases computed in a child process, so that the UI thread is never blocked.

Measured here (SciPy 1.17): ``scipy.sparse.linalg.eigsh`` in shift-invert mode holds the GIL for
its whole run, about 2 s per shape at 1-2k vertices, so a worker *thread* computing an eigenbasis
freezes the window for that long. :func:`ensure_eigenbases` therefore runs the solver in a child
Python process (``Shape.load(path, **shape.cleaning).eigenbasis(k)``, which writes corrkit's eigenbasis disk cache)
and then loads the result from the cache in this process. When the cache is disabled
(``CORRKIT_NO_CACHE=1``), a shape has no file, or the child fails, the eigenbasis is solved in
this process instead.

One eigensolver per shape at a time: the loader's precomputation after a load and a run started
meanwhile (Step pressed at once) both call :func:`ensure_eigenbases`, which holds a per-shape lock
(:func:`eigenbasis_lock`) while it solves and loads; the second caller waits (cancellably) and
then finds the eigenpairs in memory.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from corrkit.errors import CancelledError

_locks: dict[str, threading.Lock] = {}
_locks_guard = threading.Lock()

# argv: k, then a JSON list of [path, cleaning, normal_neighbours]: each mesh is cleaned as the app
# loaded it, and a cloud gets the PCA neighbourhood of its normals (the cloud-normals setting's gate
# shapes: 6), else the child would solve another shape (its content key would not be the app's) and
# the app would solve this one on its own thread
_CHILD = (
    "import json, sys\n"
    "from corrkit.shape import Shape\n"
    "k = int(sys.argv[1])\n"
    "for p, cleaning, nn in json.loads(sys.argv[2]):\n"
    "    s = Shape.load(p, **cleaning)\n"
    "    s = s if s.normal_neighbours == nn else s.with_normal_neighbours(nn)\n"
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


@contextmanager
def eigenbasis_lock(shapes: Sequence, cancelled: Callable[[], bool] = lambda: False,
                    on_wait: Callable[[], None] | None = None) -> Iterator[None]:
    """Hold the eigenbasis lock of every shape (in a fixed order); waiting checks ``cancelled()``.

    ``on_wait()`` is called once if another thread holds a lock (e.g. to say what the wait is for).
    Raises :class:`CancelledError` when cancelled while waiting.
    """
    with _locks_guard:
        locks = [_locks.setdefault(key, threading.Lock()) for key in sorted({s.content_key for s in shapes})]
    held: list[threading.Lock] = []
    try:
        for lock in locks:
            waited = False
            while not lock.acquire(timeout=0.05):
                if cancelled():
                    raise CancelledError()
                if not waited and on_wait is not None:
                    on_wait()
                waited = True
            held.append(lock)
        yield
    finally:
        for lock in reversed(held):
            lock.release()


def ensure_eigenbases(shapes: Sequence, k: int, cancelled: Callable[[], bool] = lambda: False,
                      timeout: float = 1800.0, on_wait: Callable[[], None] | None = None) -> list[str]:
    """Make ``k`` eigenpairs of every shape available in memory, one solver per shape at a time.

    Missing eigenbases are computed in a child process and loaded from the disk cache; without a
    cache (or when the child failed) they are solved here. Returns the content keys the child
    computed (empty when nothing was needed or possible). Raises :class:`CancelledError` (killing
    the child) when ``cancelled()`` becomes true; ``on_wait`` as in :func:`eigenbasis_lock`.
    """
    if k < 1:
        return []
    with eigenbasis_lock(shapes, cancelled, on_wait):
        keys = _solve_in_child(shapes, k, cancelled, timeout)
        for s in shapes:
            if cancelled():
                raise CancelledError()
            s.eigenbasis(int(min(k, s.n_vertices)))  # in memory, a disk-cache read, or the solver here
    return keys


def _solve_in_child(shapes: Sequence, k: int, cancelled: Callable[[], bool], timeout: float) -> list[str]:
    from corrkit.spectral import cache_dir

    if cache_dir() is None:
        return []
    todo = [s for s in shapes if s.path is not None and needs_eigenbasis(s, k)]
    if not todo:
        return []
    import json

    meshes = json.dumps([[str(s.path), dict(getattr(s, "cleaning", {})), int(getattr(s, "normal_neighbours", 12))]
                         for s in todo])
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(int(k)), meshes],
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
    return (proc.stdout.read() if proc.stdout else "").split()
