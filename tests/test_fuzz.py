"""Property tests (hypothesis): any bytes given to the mesh loaders or the landmark parser give a
result or a clear corrkit error, never another exception, a hang or a crash.

Mesh files are loaded in a separate worker process, so that a crash inside a native library would
be caught as a failure of the property (with the offending file kept) instead of killing pytest; a
load that takes longer than ``TIMEOUT`` seconds counts as a hang. Inputs are random bytes and
mutations (truncations, replaced bytes, inserted tokens) of small valid files of each format.
"""

from __future__ import annotations

import copy
import io
import json
import math
import os
import select
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from corrkit.errors import LandmarkError
from corrkit.landmarks import parse_landmarks, read_landmarks

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import icosphere, ply_bytes, stl_bytes  # noqa: E402

TIMEOUT = 30.0
# CI runs 60 examples per property; the recorded campaign (docs/reliability.md) runs
# CORRKIT_FUZZ_EXAMPLES=3000 CORRKIT_FUZZ_REPORT=fuzz.json python -m pytest tests/test_fuzz.py
FUZZ = settings(max_examples=int(os.environ.get("CORRKIT_FUZZ_EXAMPLES", 60)), deadline=None,
                derandomize=bool(os.environ.get("CI")),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large, HealthCheck.filter_too_much])
EXAMPLES: dict[str, int] = {}  # examples run per property, written to $CORRKIT_FUZZ_REPORT


def _count(name: str) -> None:
    EXAMPLES[name] = EXAMPLES.get(name, 0) + 1


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    out = os.environ.get("CORRKIT_FUZZ_REPORT")
    if out:
        old = json.loads(Path(out).read_text()) if Path(out).exists() else {}
        old.update(EXAMPLES)
        Path(out).write_text(json.dumps(old, indent=1, sort_keys=True))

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
    """A loader process answering one path per line; restarted after a crash or a hang."""

    def __init__(self, script: str = _WORKER, timeout: float = TIMEOUT):
        self.script, self.timeout = script, timeout
        self.proc = None
        self.dir = Path(tempfile.mkdtemp(prefix="corrkit-fuzz-"))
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
        if not list(self.dir.glob("failure*")):  # keep the files that failed, for the report
            import shutil

            shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture(scope="module")
def worker():
    w = Worker()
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


def _assert_clean(result: dict, name: str = "mesh"):
    _count(name)
    assert result["status"] in ("ok", "error"), result


@pytest.mark.parametrize("ext", [".off", ".obj", ".ply", ".stl"])
def test_random_bytes_never_crash_the_loader(worker, ext):
    @FUZZ
    @given(data=st.binary(max_size=3000))
    def check(data):
        _assert_clean(worker.load(data, ext), f"mesh random bytes {ext}")

    check()


@pytest.mark.parametrize("ext", [".off", ".obj", ".ply", ".stl"])
def test_mutated_files_never_crash_the_loader(worker, ext):
    @FUZZ
    @given(data=mutated(ext))
    def check(data):
        _assert_clean(worker.load(data, ext), f"mesh mutated {ext}")

    check()


def test_seeds_load(worker):
    for ext, seeds in SEEDS.items():
        for data in seeds:
            assert worker.load(data, ext)["status"] == "ok", ext


@pytest.mark.parametrize("script, status", [
    ("import os, sys; sys.stdin.readline(); os.abort()", "crash"),
    ("import sys, time; sys.stdin.readline(); time.sleep(60)", "hang"),
])
def test_the_harness_sees_crashes_and_hangs(script, status):
    w = Worker(script, timeout=2.0)
    try:
        assert w.load(b"OFF\n", ".off")["status"] == status
    finally:
        w.close()


@FUZZ
@given(text=st.text(max_size=400))
def test_landmark_parser_on_any_text(text):
    _count("landmark text")
    try:
        arr = parse_landmarks(text, path="fuzz.txt")
    except LandmarkError as exc:
        assert "fuzz.txt" in str(exc)
        return
    assert arr.dtype == np.int64 and arr.ndim == 2 and arr.shape[1] == 2 and (arr >= 0).all()


_LINE = st.one_of(
    st.tuples(st.integers(-5, 10**6), st.integers(-5, 10**6)).map(lambda t: f"{t[0]} {t[1]}"),
    st.sampled_from(["# comment", "", "1,2", "1\t2", "a b", "1 2 3", "7", "1.0 2", "\ufeff1 2", "3 4 # x"]),
)


@FUZZ
@given(lines=st.lists(_LINE, max_size=20), one_based=st.booleans())
def test_landmark_parser_on_landmark_like_lines(lines, one_based):
    _count("landmark lines")
    try:
        arr = parse_landmarks("\n".join(lines), one_based=one_based)
    except LandmarkError as exc:
        assert "line" in str(exc) or "used by more than one" in str(exc)
        return
    assert (arr >= 0).all() and len(np.unique(arr[:, 0])) == len(arr) == len(np.unique(arr[:, 1]))


@FUZZ
@given(data=st.binary(max_size=600))
def test_landmark_reader_on_any_bytes(data, tmp_path_factory):
    _count("landmark bytes")
    path = tmp_path_factory.mktemp("lm") / "lm.txt"
    path.write_bytes(data)
    try:
        read_landmarks(path)
    except LandmarkError as exc:
        assert "lm.txt" in str(exc)


# --------------------------------------------------------------------------------------------------
# PLY headers: mutations of the header lines only (the body stays valid)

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
        _assert_clean(worker.load(data, ".ply"), "mesh PLY header")

    check()


# --------------------------------------------------------------------------------------------------
# Maps and ground truth (text with an index-base header, .npy)

_MAP_LINES = st.one_of(
    st.integers(-3, 200).map(str),
    st.sampled_from(["# index-base: 0", "# index-base: 1", "# index-base: x", "# index-base:", "# index-base: 2",
                     "# a comment", "", "1.5", "nan", "1e3", "99999999999999999999999", "-0", "7 8", "\ufeff3",
                     "0x10", "\x00", "# index-base: 1 extra", "  4  "]),
)


@FUZZ
@given(lines=st.lists(_MAP_LINES, max_size=40), n_target=st.one_of(st.none(), st.integers(0, 40)),
       n_source=st.one_of(st.none(), st.integers(1, 200)), one_based=st.one_of(st.none(), st.booleans()),
       suffix=st.sampled_from([".txt", ".vts", ".map"]))
def test_map_reader_on_map_like_text(lines, n_target, n_source, one_based, suffix, tmp_path_factory):
    from corrkit.errors import MapError
    from corrkit.mapio import read_p2p

    _count("map text")
    path = tmp_path_factory.mktemp("map") / f"m{suffix}"
    path.write_text("\n".join(lines), encoding="utf-8")
    try:
        arr = read_p2p(path, n_target, n_source, one_based)
    except MapError as exc:
        assert path.name in str(exc)
        return
    # -1 is a target vertex with no counterpart (partial pairs); nothing below it may come back
    assert arr.dtype == np.int64 and arr.ndim == 1 and (arr >= -1).all()
    assert n_target is None or len(arr) == n_target
    assert n_source is None or not len(arr) or arr.max() < n_source


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


_NPY_SEEDS = [_npy(np.arange(30)), _npy(np.arange(30, dtype=np.uint8)), _npy(np.arange(30.0)),
              _npy(np.arange(30.0) + 0.5), _npy(np.zeros((5, 6), np.int64)), _npy(np.array([True, False])),
              _npy(np.array([np.nan, 1.0])), _npy(np.array(3)), _npy(np.array(["a", "b"]))]


@FUZZ
@given(seed=st.sampled_from(_NPY_SEEDS), edits=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)),
                                                       max_size=4), cut=st.one_of(st.none(), st.integers(0, 400)))
def test_map_reader_on_mutated_npy(seed, edits, cut, tmp_path_factory):
    from corrkit.errors import MapError
    from corrkit.mapio import read_p2p

    _count("map npy")
    data = bytearray(seed)
    for pos, byte in edits:
        if data:
            data[pos % len(data)] = byte
    if cut is not None:
        del data[cut:]
    path = tmp_path_factory.mktemp("npy") / "m.npy"
    path.write_bytes(bytes(data))
    try:
        arr = read_p2p(path, n_source=40)
    except MapError as exc:
        assert "m.npy" in str(exc)
        return
    assert arr.dtype == np.int64 and arr.ndim == 1 and (arr >= -1).all() and (not len(arr) or arr.max() < 40)


# --------------------------------------------------------------------------------------------------
# Sessions and autosaves: a valid document with a few fields replaced by arbitrary JSON

_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**30), 10**30) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=8,
)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:6]):
            yield from _paths(v, (*prefix, i))


@st.composite
def mutated_document(draw, base):
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        path = draw(st.sampled_from(paths))
        if not path:
            doc = draw(_JSON)
            continue
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()) and isinstance(parent, dict):
            parent.pop(path[-1], None)
        else:
            parent[path[-1]] = draw(_JSON)
        if not isinstance(doc, (dict, list)):
            break
    return doc


def _text(doc) -> str:
    try:
        return json.dumps(doc)
    except (ValueError, TypeError):
        return "{}"


@pytest.fixture(scope="module")
def small_pair(tmp_path_factory):
    from hostile import session_document
    from make_corpus import icosphere, write_off

    out = tmp_path_factory.mktemp("session_pair")
    V, F = icosphere(2)
    perm = np.random.default_rng(0).permutation(len(V))
    write_off(out / "source.off", V, F)
    write_off(out / "target.off", V[perm], np.argsort(perm)[F])
    return out, session_document(out, "source.off", "target.off", perm, np.argsort(perm))


def test_session_reader_on_mutated_sessions(small_pair):
    from corrkit.export import SessionError, read_session

    out, base = small_pair

    @FUZZ
    @given(doc=mutated_document(base))
    def check(doc):
        _count("session")
        path = out / "fuzz_session.json"
        path.write_text(_text(doc))
        try:
            s = read_session(path)
        except SessionError as exc:
            assert "fuzz_session.json" in str(exc) and "\n" not in str(exc)
            return
        assert s.landmarks.dtype == np.int64 and s.landmarks.shape[1:] == (2,)
        assert s.p2p_file is None or s.p2p_file.dtype == np.int64
        assert s.C is None or np.isfinite(s.C).all()
        assert all(isinstance(v, (type(None), bool, int, float, str)) for v in s.init_params.values())

    check()


def test_session_reader_on_mutated_text(small_pair):
    from corrkit.export import SessionError, read_session

    out, base = small_pair
    text = json.dumps(base)

    @FUZZ
    @given(cuts=st.lists(st.tuples(st.integers(0, len(text)), st.sampled_from(["[", "{", "}", "]", ",", '"', "9" * 50,
                                                                           "NaN", "-", "\\", "\ud800", ""])),
                         min_size=1, max_size=4))
    def check(cuts):
        _count("session text")
        t = text
        for pos, piece in cuts:
            t = t[:pos] + piece + t[pos + 1:]
        path = out / "fuzz_text.json"
        path.write_text(t, encoding="utf-8", errors="surrogatepass")
        try:
            read_session(path)
        except SessionError as exc:
            assert "fuzz_text.json" in str(exc)

    check()


def test_autosave_reader_on_mutated_autosaves(tmp_path_factory):
    from corrkit_app import autosave

    out = tmp_path_factory.mktemp("autosave")
    base = {"version": 1, "source": "/a.off", "target": "/b.off", "n_source_file_vertices": 10,
            "n_target_file_vertices": 10, "landmarks": [{"source": 1, "target": 2, "name": "a", "uid": 1}],
            "saved_landmarks": [], "dirty": False, "landmark_path": None,
            "view": {"cameras": [{"R": np.eye(3).tolist(), "offset": [0, 0, 0], "distance": 2.0}], "linked": True,
                     "color_mode": "correspondence"}, "saved_at": "now"}

    @FUZZ
    @given(doc=mutated_document(base))
    def check(doc):
        _count("autosave")
        path = out / "a.json"
        path.write_text(_text(doc))
        try:
            data = autosave.read_autosave(path)
        except autosave.AutosaveDamaged as exc:
            assert exc.kept is not None and exc.kept.exists()
            exc.kept.unlink()
            return
        if data is not None:
            for lm in data.get("landmarks", []):
                int(lm["source"]), int(lm["target"]), int(lm["uid"])  # what the window does with them
            for cam in data.get("view", {}).get("cameras", []):
                assert np.isfinite(np.asarray(cam["R"], float)).all() and math.isfinite(cam["distance"])

    check()


# --------------------------------------------------------------------------------------------------
# MeshLab .pp files


@FUZZ
@given(text=st.one_of(st.text(max_size=300), st.builds(
    lambda pts: "<PickedPoints>" + "".join(f'<point name={n!r} x={x!r} y="1" z="2"/>' for n, x in pts)
    + "</PickedPoints>",
    st.lists(st.tuples(st.sampled_from(["a", "b", "", "a b", "&amp;"]),
                       st.sampled_from(["1", "nan", "inf", "", "x", "1e999"])), max_size=5))))
def test_pp_parser_on_any_text(text):
    from corrkit.pickpoints import parse_pp

    _count("pp")
    try:
        points = parse_pp(text, path="fuzz.pp")
    except LandmarkError as exc:
        assert "fuzz.pp" in str(exc)
        return
    assert all(np.isfinite(p.position).all() for p in points)


# --------------------------------------------------------------------------------------------------
# Parameters: --set NAME=VALUE for every initialiser and refiner

_VALUES = st.one_of(
    st.text(max_size=12),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**25), 10**25).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "-1e999", "none", "", "0", "-0", "1_000", " 5 ", "true", "off",
                     "0x10", "1e-400", "9" * 5000, "2.0", "adjoint", "sinkhorn"]),
)


def _plugin_specs():
    from corrkit.registry import registry

    reg = registry()
    return reg.of_kind("initialiser"), reg.of_kind("refiner")


INITS, REFINERS = _plugin_specs()


@FUZZ
@given(init=st.sampled_from(INITS), refiner=st.sampled_from(REFINERS), data=st.data())
def test_parameters_are_accepted_only_within_their_declarations(init, refiner, data):
    from corrkit.cli import route_parameters
    from corrkit.errors import ParameterError

    _count("parameters")
    names = [p.name for p in refiner.params] + [f"init.{p.name}" for p in init.params] + ["bogus", "init.", "=x"]
    items = data.draw(st.lists(st.tuples(st.sampled_from(names), _VALUES).map(lambda t: f"{t[0]}={t[1]}"),
                               min_size=1, max_size=4))
    try:
        ivals, rvals = route_parameters(items, init, refiner)
        resolved = [(init, init.resolve(ivals)), (refiner, refiner.resolve(rvals))]
    except ParameterError:
        return
    for spec, values in resolved:
        for p in spec.params:
            v = values[p.name]
            if v is None:
                assert p.optional or p.default is None
                continue
            if p.type == "float":
                assert isinstance(v, float) and math.isfinite(v)
            if p.type in ("int", "float"):
                assert (p.low is None or v > p.low or (v == p.low and not p.low_exclusive))
                assert p.high is None or v <= p.high
            if p.type == "choice":
                assert v in p.choices
