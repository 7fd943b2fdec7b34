"""Property tests (hypothesis): sessions and autosaves, valid documents with a few fields replaced
by arbitrary JSON (or their text mutated), are read or refused with a clear corrkit error.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fuzz_fixtures import FUZZ, count_example
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent / "corpus"))
from make_corpus import icosphere  # noqa: E402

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
    from make_corpus import write_off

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
        count_example("session")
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
        count_example("session text")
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
        count_example("autosave")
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
