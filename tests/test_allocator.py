"""corrkit.allocator.tune_allocator: glibc keeps freed buffers in the heap, observed through mallinfo2."""

from __future__ import annotations

import ctypes
import json
import platform
import subprocess
import sys
import textwrap

import pytest

import corrkit.allocator as allocator

GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"

# A fresh process per case, so that the settings of one never leak into the other. It mallocs a
# 40 MB block: glibc's own mmap threshold never grows past 32 MB (64-bit), so untuned the block is
# an mmap of its own; below the tuned 64 MB threshold it comes from the heap, and the 256 MB trim
# threshold keeps it there after free. mallinfo2 (glibc >= 2.33) reports both.
PROBE = textwrap.dedent("""
    import ctypes, ctypes.util, json, sys
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    fields = ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
              "fordblks", "keepcost")
    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in fields]
    libc.mallinfo2.restype = MallInfo2
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    applied = None
    if sys.argv[1] == "tuned":
        from corrkit.allocator import tune_allocator
        applied = tune_allocator()
    info = lambda: {name: getattr(libc.mallinfo2(), name) for name in ("arena", "hblkhd", "uordblks", "fordblks")}
    before = info()
    block = libc.malloc(40 << 20)
    during = info()
    libc.free(block)
    after = info()
    print(json.dumps({"applied": applied, "before": before, "during": during, "after": after}))
""")


def _probe(mode: str) -> dict:
    r = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _has_mallinfo2() -> bool:
    try:
        ctypes.CDLL("libc.so.6").mallinfo2  # noqa: B018
    except (OSError, AttributeError):
        return False
    return True


MB = 1 << 20


@pytest.mark.skipif(not (GLIBC and _has_mallinfo2()), reason="needs glibc >= 2.33 (mallinfo2)")
def test_tuned_process_serves_a_40mb_block_from_the_heap_and_keeps_it():
    untuned, tuned = _probe("plain"), _probe("tuned")
    # glibc's defaults: a separate mapping, returned to the system on free.
    assert untuned["during"]["hblkhd"] - untuned["before"]["hblkhd"] >= 40 * MB
    assert untuned["after"]["hblkhd"] == untuned["before"]["hblkhd"]
    # Tuned: no new mapping; the heap grows by the block and still holds it, free, afterwards.
    assert tuned["applied"] is True
    assert tuned["during"]["hblkhd"] == tuned["before"]["hblkhd"]
    assert tuned["during"]["uordblks"] - tuned["before"]["uordblks"] >= 40 * MB
    assert tuned["after"]["arena"] == tuned["during"]["arena"]
    assert tuned["after"]["fordblks"] - tuned["during"]["fordblks"] >= 40 * MB


def test_a_no_op_returning_false_off_linux(monkeypatch):
    monkeypatch.setattr(allocator, "_applied", False)
    monkeypatch.setattr(allocator.sys, "platform", "darwin")
    assert allocator.tune_allocator() is False


def test_a_no_op_returning_false_without_mallopt(monkeypatch):
    """musl and other C libraries have no mallopt: nothing is changed and the caller is told."""

    class NoMallopt:
        def __init__(self, *args, **kwargs):
            pass

        def __getattr__(self, name):
            raise AttributeError(name)

    monkeypatch.setattr(allocator, "_applied", False)
    monkeypatch.setattr(allocator.sys, "platform", "linux")
    monkeypatch.setattr(allocator.ctypes, "CDLL", NoMallopt)
    assert allocator.tune_allocator() is False
