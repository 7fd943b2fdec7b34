"""Property tests (hypothesis): any bytes given to the mesh loaders give a mesh or a clear corrkit
error, never another exception, a hang or a crash.

Mesh files are loaded in a separate worker process, so that a crash inside a native library would
be caught as a failure of the property (with the offending file kept, in the test's pytest temporary
folder, which pytest rotates) instead of killing pytest; a load that takes longer than ``TIMEOUT``
seconds counts as a hang. Inputs are random bytes and mutations (truncations, replaced bytes,
inserted tokens) of small valid files of each format, and mutations of PLY header lines.
"""

from __future__ import annotations

import json
import select
import subprocess
import sys
from pathlib import Path

import pytest
from fuzz_fixtures import FUZZ, count_example
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import icosphere, ply_bytes, stl_bytes  # noqa: E402

TIMEOUT = 30.0


_WORKER = r"""
import json, sys, warnings
import numpy as np
warnings.simplefilter("ignore")
from corrkit.errors import CorrkitError, ShapeError
from corrkit.meshio import load_mesh
for line in sys.stdin:
    path = json.loads(line)
    try:
        m = load_mesh(path)
        n_file = len(m.file_to_clean)
        ok = (m.vertices.ndim == 2 and m.vertices.shape[1] == 3 and np.isfinite(m.vertices).all()
              and m.faces.min() >= 0 and m.faces.max() < len(m.vertices) and len(m.clean_to_file) == len(m.vertices)
              and (m.file_to_clean >= 0).all() and (m.file_to_clean < len(m.vertices)).all()
              and (m.clean_to_file < n_file).all())
        out = {"status": "ok" if ok else "invalid", "n": len(m.vertices)}
    except ShapeError as exc:
        out = {"status": "error", "msg": str(exc)}
    except CorrkitError as exc:
        out = {"status": "other", "msg": f"{type(exc).__name__}: {exc}"}
    except Exception as exc:
        out = {"status": "other", "msg": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(out), flush=True)
"""


class Worker:
    """A loader process answering one path per line; restarted after a crash or a hang. ``folder`` (a
    pytest temporary folder) holds the cases, and the inputs that crashed or hung the loader."""

    def __init__(self, folder: Path, script: str = _WORKER, timeout: float = TIMEOUT):
        self.script, self.timeout = script, timeout
        self.proc = None
        self.dir = Path(folder)
        self.count = 0

    def _start(self):
        self.proc = subprocess.Popen([sys.executable, "-c", self.script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, bufsize=1)

    def load(self, data: bytes, ext: str) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.count += 1
        path = self.dir / f"case{self.count % 8}{ext}"
        path.write_bytes(data)
        self.proc.stdin.write(json.dumps(str(path)) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], self.timeout)
        if not ready:
            self.proc.kill()
            self.proc = None
            return {"status": "hang", "file": self._keep(data, ext)}
        line = self.proc.stdout.readline()
        if not line:
            code = self.proc.wait()
            self.proc = None
            return {"status": "crash", "code": code, "file": self._keep(data, ext)}
        return json.loads(line)

    def _keep(self, data: bytes, ext: str) -> str:
        keep = self.dir / f"failure{self.count}{ext}"
        keep.write_bytes(data)
        return str(keep)

    def close(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture(scope="module")
def worker(tmp_path_factory):
    w = Worker(tmp_path_factory.mktemp("fuzz"))
    yield w
    w.close()


def _seeds() -> dict[str, list[bytes]]:
    V, F = icosphere(2)  # 162 vertices: above the 50-vertex minimum, small enough to load fast
    verts = [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in V]
    off = "\n".join([f"OFF\n{len(V)} {len(F)} 0", *verts, *(f"3 {a} {b} {c}" for a, b, c in F)]) + "\n"
    obj = "\n".join([*(f"v {v}" for v in verts), *(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F)]) + "\n"
    ascii_stl = ["solid s"]
    for f in F[:80]:
        ascii_stl += ["facet normal 0 0 0", "outer loop", *(f"vertex {verts[i]}" for i in f), "endloop", "endfacet"]
    ascii_stl.append("endsolid s")
    off, obj = off.encode(), obj.encode()
    return {".off": [off], ".obj": [obj], ".ply": [ply_bytes(V, F, True), ply_bytes(V, F, False)],
            ".stl": [stl_bytes(V, F), ("\n".join(ascii_stl) + "\n").encode()]}


SEEDS = _seeds()


TOKENS = [b"nan", b"-1", b"0", b"3", b"4", b"99999999999999999999", b"1e999", b"-inf", b"\n", b" ", b"#",
          b"\0", b"\xff\xfe", b"/", b"f", b"v", b"end_header\n", b"element face 2\n", b"OFF", b"2147483647"]


@st.composite
def mutated(draw, ext: str):
    """A valid seed file of format ``ext`` with a few random edits."""
    data = bytearray(draw(st.sampled_from(SEEDS[ext])))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["truncate", "replace", "insert", "delete", "token"]))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "truncate":
            del data[pos:]
        elif op == "replace" and data:
            data[pos] = draw(st.integers(0, 255))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 64))]
        else:  # replace a whitespace-separated token by a nasty one
            end = pos
            while end < len(data) and data[end] not in b" \n\t":
                end += 1
            data[pos:end] = draw(st.sampled_from(TOKENS))
    return bytes(data)


def assert_clean(result: dict, name: str = "mesh"):
    count_example(name)
    assert result["status"] in ("ok", "error"), result


@pytest.mark.parametrize("ext", [".off", ".obj", ".ply", ".stl"])
def test_random_bytes_never_crash_the_loader(worker, ext):
    @FUZZ
    @given(data=st.binary(max_size=3000))
    def check(data):
        assert_clean(worker.load(data, ext), f"mesh random bytes {ext}")

    check()


@pytest.mark.parametrize("ext", [".off", ".obj", ".ply", ".stl"])
def test_mutated_files_never_crash_the_loader(worker, ext):
    @FUZZ
    @given(data=mutated(ext))
    def check(data):
        assert_clean(worker.load(data, ext), f"mesh mutated {ext}")

    check()


def test_seeds_load(worker):
    for ext, seeds in SEEDS.items():
        for data in seeds:
            assert worker.load(data, ext)["status"] == "ok", ext


@pytest.mark.parametrize("script, status", [
    ("import os, sys; sys.stdin.readline(); os.abort()", "crash"),
    ("import sys, time; sys.stdin.readline(); time.sleep(60)", "hang"),
])
def test_the_harness_sees_crashes_and_hangs(script, status, tmp_path):
    """(Its dirs were ``tempfile.mkdtemp`` ones, kept for the failure it makes on purpose: two left in
    /tmp per run, 38 on this machine by round 15.)"""
    w = Worker(tmp_path, script, timeout=2.0)
    try:
        assert w.load(b"OFF\n", ".off")["status"] == status
    finally:
        w.close()


_PLY_HEADER_TOKENS = [b"element", b"property", b"list", b"uchar", b"float", b"double", b"int", b"nan", b"-1", b"1.5",
                      b"99999999999999999999", b"vertex", b"face", b"vertex_indices", b"comment", b"obj_info",
                      b"format", b"ascii", b"binary_big_endian", b"2.0", b"end_header", b"\r", b"\t", b"x", b"0"]


@st.composite
def ply_header_mutated(draw):
    data = draw(st.sampled_from(SEEDS[".ply"]))
    head, sep, body = data.partition(b"end_header\n")
    lines = head.split(b"\n")
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(1, max(len(lines) - 1, 1)))
        op = draw(st.sampled_from(["token", "drop", "duplicate", "insert"]))
        if op == "drop" and len(lines) > 2:
            del lines[i]
        elif op == "duplicate" and i < len(lines):
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, b" ".join(draw(st.lists(st.sampled_from(_PLY_HEADER_TOKENS), min_size=1, max_size=5))))
        elif i < len(lines):
            toks = lines[i].split() or [b""]
            toks[draw(st.integers(0, len(toks) - 1))] = draw(st.sampled_from(_PLY_HEADER_TOKENS))
            lines[i] = b" ".join(toks)
    return b"\n".join(lines) + sep + body


def test_ply_header_mutations_never_crash_the_loader(worker):
    @FUZZ
    @given(data=ply_header_mutated())
    def check(data):
        assert_clean(worker.load(data, ".ply"), "mesh PLY header")

    check()
