"""Property tests (hypothesis): landmark files, map and ground-truth files (text and .npy) and
MeshLab .pp files give their contents or a clear corrkit error, never another exception.
"""

from __future__ import annotations

import io

import numpy as np
from fuzz_fixtures import FUZZ, count_example
from hypothesis import given
from hypothesis import strategies as st

from corrkit.errors import LandmarkError
from corrkit.landmarks import parse_landmarks, read_landmarks


@FUZZ
@given(text=st.text(max_size=400))
def test_landmark_parser_on_any_text(text):
    count_example("landmark text")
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
    count_example("landmark lines")
    try:
        arr = parse_landmarks("\n".join(lines), one_based=one_based)
    except LandmarkError as exc:
        assert "line" in str(exc) or "used by more than one" in str(exc)
        return
    assert (arr >= 0).all() and len(np.unique(arr[:, 0])) == len(arr) == len(np.unique(arr[:, 1]))


@FUZZ
@given(data=st.binary(max_size=600))
def test_landmark_reader_on_any_bytes(data, tmp_path_factory):
    count_example("landmark bytes")
    path = tmp_path_factory.mktemp("lm") / "lm.txt"
    path.write_bytes(data)
    try:
        read_landmarks(path)
    except LandmarkError as exc:
        assert "lm.txt" in str(exc)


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

    count_example("map text")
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

    count_example("map npy")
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


@FUZZ
@given(text=st.one_of(st.text(max_size=300), st.builds(
    lambda pts: "<PickedPoints>" + "".join(f'<point name={n!r} x={x!r} y="1" z="2"/>' for n, x in pts)
    + "</PickedPoints>",
    st.lists(st.tuples(st.sampled_from(["a", "b", "", "a b", "&amp;"]),
                       st.sampled_from(["1", "nan", "inf", "", "x", "1e999"])), max_size=5))))
def test_pp_parser_on_any_text(text):
    from corrkit.pickpoints import parse_pp

    count_example("pp")
    try:
        points = parse_pp(text, path="fuzz.pp")
    except LandmarkError as exc:
        assert "fuzz.pp" in str(exc)
        return
    assert all(np.isfinite(p.position).all() for p in points)
