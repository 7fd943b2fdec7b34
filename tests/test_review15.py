"""Defects found by review15 in round 15's library changes (docs/studies/review15.md); each test fails
without its fix."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import pytest


def test_the_point_cloud_area_warning_does_not_round_its_ratio_up_to_the_threshold():
    # FAUST_r 012 (mesh) against 047 (its vertex cloud) are two subjects: the areas are 0.6462 and
    # 0.5787 (the cloud's Laplacian areas), 89.56 %, under AUTO_AREA_RATIO = 0.9, so the pair is
    # matched as complete with a ShapeWarning; it said "one shape has 90 % of the other's area",
    # which reads as the threshold itself, not under it.
    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality

    mesh = SimpleNamespace(area=0.6461769, is_point_cloud=False)
    cloud = SimpleNamespace(area=0.5786855, is_point_cloud=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert detect_partiality(mesh, cloud) is None
    (w,) = [c for c in caught if issubclass(c.category, ShapeWarning)]
    text = str(w.message)
    assert "89.5 % of the other's area" in text and "under 90 %" in text


@pytest.mark.parametrize(("ratio", "said"), [(0.5, "50.0 %"), (0.8999, "89.9 %")])
def test_the_point_cloud_area_warning_never_rounds_up_to_the_threshold(ratio, said):
    from corrkit.errors import ShapeWarning
    from corrkit.partial import detect_partiality

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        detect_partiality(SimpleNamespace(area=1.0, is_point_cloud=True),
                          SimpleNamespace(area=ratio, is_point_cloud=False))
    (w,) = [c for c in caught if issubclass(c.category, ShapeWarning)]
    assert f"one shape has {said} of the other's area" in str(w.message)


def test_a_cancel_during_a_partial_targets_start_hypotheses_stops_before_the_next_one(cut_pair, monkeypatch):
    # partial_hypotheses=branched (the default since round 15) refines up to five starts of a
    # 2-landmark partial target cheaply (1.5-4 s each on FAUST_r cuts) with no checkpoint between
    # them: a Cancel during the initial map waited for all of them.
    import threading

    import numpy as np

    import corrkit.partial_select as partial_select
    from corrkit.cancel import cancellable
    from corrkit.errors import CancelledError
    from corrkit.pipeline import initial_map

    full, part, kept, _, _ = cut_pair
    on = np.random.default_rng(2).choice(len(kept), 2, replace=False)
    lm = np.stack([kept[on], on], axis=1)
    stop, calls, real = threading.Event(), [], partial_select.cheaply_refined

    def refined_then_cancelled(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append(1)  # one hypothesis refined
        stop.set()  # the user presses Cancel during the first hypothesis's refinement
        return out

    monkeypatch.setattr(partial_select, "cheaply_refined", refined_then_cancelled)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(CancelledError), cancellable(stop.is_set):
            initial_map(full, part, lm, "fmap", {"partial_hypotheses": "branched"})
    assert len(calls) == 1


@pytest.mark.parametrize("kind", ["header", "npy"])
def test_a_map_file_whose_base_is_fixed_at_0_is_not_offered_as_1_based(tmp_path, kind):
    # The app offers to read a map refused as 0-based as 1-based when it looks so (no index 0, the
    # largest = the source's vertex count). A file that says '# index-base: 0', or a .npy (always
    # 0-based), is read 0-based whatever is asked: a 'Yes' read it the same way and failed again
    # with the same error.
    import numpy as np

    from corrkit_app.files import map_looks_one_based

    source, target = SimpleNamespace(n_file_vertices=5), SimpleNamespace(n_file_vertices=6)
    values = np.array([1, 2, 3, 4, 5, 5])
    if kind == "header":
        path = tmp_path / "map.txt"
        path.write_text("# index-base: 0\n" + "\n".join(map(str, values)) + "\n")
    else:
        path = tmp_path / "map.npy"
        np.save(path, values)
    assert not map_looks_one_based(path, source, target)
    plain = tmp_path / "plain.txt"
    plain.write_text("\n".join(map(str, values)) + "\n")
    assert map_looks_one_based(plain, source, target)  # no header: the offer stands


def test_corrkit_batch_leaves_out_a_landmark_on_a_dropped_piece_as_match_does(tmp_path, capsys):
    # user15 left a landmark on a piece dropped at load out (with a warning) in the app and in
    # `corrkit match`; `corrkit batch` still mapped it to the kept vertex standing for it
    # (file_to_clean), pinning another place, and said nothing.
    import shutil

    import numpy as np
    from test_user15 import _torus_with_debris

    from corrkit.batch import match_collection
    from corrkit.cli import main

    src, tgt, n = _torus_with_debris(tmp_path)
    folder = tmp_path / "shapes"
    folder.mkdir()
    for p in (src, tgt):
        shutil.copy(p, folder / p.name)
    lm_dir = tmp_path / "lm"
    lm_dir.mkdir()
    (lm_dir / "src__tgt.txt").write_text(f"0 0\n100 100\n200 200\n300 {n + 1}\n")
    out = tmp_path / "out"
    summary = match_collection(folder, out, [("src", "tgt")], refine="nn", landmarks_dir=lm_dir, evaluate=False,
                               scheduler="local", threads_per_worker=1, progress=False, dashboard=False)
    (record,) = summary["pairs"]
    assert record["status"] == "done", record
    assert any("landmark 4 left out" in note for note in record["warnings"]), record
    expected = tmp_path / "expected.txt"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["match", str(src), str(tgt), "--landmarks", str(lm_dir / "src__tgt.txt"), "--refine", "nn",
                     "--threads", "1", "--quiet", "--out", str(expected)]) == 0
    capsys.readouterr()
    np.testing.assert_array_equal(np.loadtxt(out / "src__tgt.txt", comments="#", dtype=np.int64),
                                  np.loadtxt(expected, comments="#", dtype=np.int64))


def test_corrkit_match_says_when_every_landmark_was_left_out(tmp_path, capsys):
    # With every landmark on a dropped piece, corrkit match warned "landmark i left out" for each and
    # then "holds no landmark pairs", which is not true of the file.
    from test_user15 import _torus_with_debris

    from corrkit.cli import main
    from corrkit.landmarks import LandmarkWarning

    src, tgt, n = _torus_with_debris(tmp_path)
    lm = tmp_path / "lm.txt"
    lm.write_text(f"0 {n}\n100 {n + 1}\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["match", str(src), str(tgt), "--landmarks", str(lm), "--refine", "nn", "--quiet",
                     "--out", str(tmp_path / "map.txt")]) == 0
    texts = [str(w.message) for w in caught if issubclass(w.category, LandmarkWarning)]
    assert not any("holds no landmark pairs" in t for t in texts), texts
    assert any("all its 2 landmark pairs were left out" in t for t in texts), texts
