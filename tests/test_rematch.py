"""Re-matching after a landmark edit (corrkit.rematch) and the CLI's --confidence / --suggestions."""

import os
import subprocess
import sys

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy, write_off

from corrkit import fmap
from corrkit.pipeline import run_match
from corrkit.rematch import PairSession
from corrkit.shape import Shape

PARAMS = {"k_max": 24, "k_step": 4, "smooth_steps": 1}
INIT = {"k": 10, "descriptor_k": 24}


@pytest.fixture(scope="module")
def pair():
    V, F = bumpy_torus(32, 14)
    V2, F2, perm = permuted_copy(V, F, seed=6)
    return Shape(V, F), Shape(V2, F2), perm


def _landmarks(perm, targets):
    targets = np.asarray(targets)
    return np.stack([perm[targets], targets], axis=1)


def test_fast_then_full_stage_with_every_landmark_pinned(pair):
    M, N, perm = pair
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)
    session.prepare()
    lm = _landmarks(perm, [3, 150, 301])
    steps = []
    results = list(session.rematch(lm, full=True, on_step=lambda stage, s: steps.append(stage)))
    assert [r.stage for r in results] == ["fast", "full"]
    assert set(steps) == {"fast", "full"}
    for r in results:
        np.testing.assert_array_equal(r.p2p[lm[:, 1]], lm[:, 0])
        assert r.residuals.shape == (3,)
        assert np.mean(r.p2p == perm) > 0.9
        assert r.timings["since_edit"] >= r.timings["refinement"] > 0
    # The full stage is the pipeline's own result for these landmarks.
    ref = run_match(M, N, lm, init_params=INIT, refiner="ifm", refine_params=PARAMS, threads=1)
    np.testing.assert_array_equal(results[-1].p2p, ref.p2p)
    conf = session.confidence(results[-1])
    assert conf.shape == (N.n_vertices,) and conf.min() >= 0 and conf.max() <= 1
    picks = session.suggestions(results[-1], 3, confidence=conf)
    assert len(picks) == 3 and not set(picks.tolist()) & set(lm[:, 1].tolist())


def test_the_fast_stages_thread_count_changes_no_map():
    # The fast stage runs on fast_threads (default 1) inside the session's budget: the same maps as
    # with two threads (row blocks on the pool: 1152 rows make two blocks on two cores) and as a
    # one-thread session.
    V, F = bumpy_torus(48, 24)
    V2, F2, perm = permuted_copy(V, F, seed=3)
    M, N = Shape(V, F), Shape(V2, F2)
    lm = _landmarks(perm, [3, 150, 301, 800])
    maps = []
    for threads, fast_threads in ((2, 1), (2, 2), (1, None)):
        session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200},
                              threads=threads, fast_threads=fast_threads)
        session.prepare()
        maps.append([(r.stage, r.p2p, r.C) for r in session.rematch(lm, full=True)])
    assert PairSession(M, N).fast_threads == 1
    for other in maps[1:]:
        for (stage, p2p, C), (stage2, p2p2, C2) in zip(maps[0], other, strict=True):
            assert stage == stage2
            np.testing.assert_array_equal(p2p, p2p2)
            np.testing.assert_allclose(C, C2, rtol=0, atol=1e-12)


def test_an_edit_computes_only_the_new_landmarks_descriptor_columns(pair, monkeypatch):
    M, N, perm = pair
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)
    session.prepare()
    list(session.rematch(_landmarks(perm, [3, 150])))
    computed = []
    original = fmap.orientation_operators

    def counting(V, F, evecs, descriptors, setup=None):
        computed.append(descriptors.shape[1])
        return original(V, F, evecs, descriptors, setup)

    monkeypatch.setattr(fmap, "orientation_operators", counting)
    list(session.rematch(_landmarks(perm, [3, 150, 77])))  # vertex 77 is new to these shapes
    # one new landmark on each shape: its landmark_energies (16) columns only
    assert computed == [16, 16]


def test_the_edit_independent_caches_change_no_map(monkeypatch):
    # The same edits on one session, with the caches warm and with them bypassed (what each edit
    # computed before they existed): bit-identical maps, in both stages.
    from corrkit import descriptors, wavelet_loop
    from corrkit.wavelets import meyer_frame

    V, F = bumpy_torus(32, 14)
    V2, F2, perm = permuted_copy(V, F, seed=6)
    M, N = Shape(V, F), Shape(V2 * [1.0, 1.08, 0.95], F2)  # stretched: the two spectra differ
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)
    session.prepare()
    edits = [[3, 150], [3, 150, 77], [3, 150, 301], [3, 301]]
    warm = [list(session.rematch(_landmarks(perm, rows), full=True)) for rows in edits]
    monkeypatch.setattr(wavelet_loop, "cached_frame", lambda ev, n: meyer_frame(ev, n, float(ev[-1])))
    monkeypatch.setattr(descriptors, "_global_kernels",
                        lambda shape, kernels, ev, vecs, n, sub: kernels(ev, vecs, n)[:, ::sub])
    monkeypatch.setattr(fmap, "_probes", fmap._probes.__wrapped__)
    for rows, expected in zip(edits, warm, strict=True):
        fresh = list(session.rematch(_landmarks(perm, rows), full=True))
        for a, b in zip(expected, fresh, strict=True):
            np.testing.assert_array_equal(a.p2p, b.p2p)
            np.testing.assert_array_equal(a.C, b.C)
            np.testing.assert_array_equal(a.init.C, b.init.C)


def test_a_cached_frame_is_the_frame_of_exactly_its_eigenvalues():
    from corrkit.wavelet_loop import cached_frame
    from corrkit.wavelets import meyer_frame

    a = np.array([0.0, 0.5, 1.0, 2.0])
    b = np.array([0.0, 0.5, 1.0, 2.0 + 1e-9])  # same length, one ulp-scale change: its own frame
    for ev in (a, b, a):
        frame = cached_frame(ev, 5)
        np.testing.assert_array_equal(frame, meyer_frame(ev, 5, float(ev[-1])))
        assert not frame.flags.writeable
    assert cached_frame(a, 5) is cached_frame(a.copy(), 5) and cached_frame(a, 4).shape == (4, 4)


def test_the_cached_descriptor_columns_follow_a_new_eigenbasis():
    from corrkit.descriptors import wks, wks_descriptor

    V, F = bumpy_torus(16, 8)
    shape = Shape(V, F)
    evals, evecs = shape.eigenbasis(20)
    first = wks_descriptor(shape, None, descriptor_k=20, n_descriptors=10, subsample=2)
    np.testing.assert_array_equal(first, wks(evals, evecs, 10)[:, ::2])
    assert wks_descriptor(shape, None, descriptor_k=20, n_descriptors=10, subsample=2) is not first  # a copy
    # another eigenbasis with the same eigenvalues (here scaled vectors): recomputed, not the cached value
    shape._eig = (evals.copy(), 2.0 * evecs)
    again = wks_descriptor(shape, np.array([0]), descriptor_k=20, n_descriptors=10, subsample=2)
    np.testing.assert_array_equal(again[:, :5], wks(evals, 2.0 * evecs, 10)[:, ::2])
    assert not np.allclose(again[:, :5], first)


def test_after_prepare_a_confidence_call_solves_no_target_row_and_gives_the_fresh_value():
    # prepare() solves the target's anchor rows and builds its smoother, so a confidence call only
    # solves the source's rows for the anchors' images; the values equal map_confidence on fresh
    # shapes (nothing cached), for the first map and for a later one with other landmarks.
    from corrkit import constraints
    from corrkit.confidence import map_confidence

    V, F = bumpy_torus(32, 14)
    V2, F2, perm = permuted_copy(V, F, seed=6)
    M, N = Shape(V, F), Shape(V2, F2)
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)
    timings = session.prepare()
    assert session.confidence_prepared and timings["confidence"] > 0
    solved = []
    solver = constraints._geodesic_cache[N]["solver"]
    original = solver.distances
    solver.distances = lambda rows: (solved.append(list(rows)), original(rows))[1]
    try:
        for landmarks in (_landmarks(perm, [3, 150, 301]), _landmarks(perm, [3, 77])):
            result = next(session.rematch(landmarks))
            solved.clear()  # the refiner's new landmark rows are not the confidence's
            conf = session.confidence(result)
            assert solved == []
            fresh_M, fresh_N = Shape(V, F), Shape(V2, F2)
            ref = map_confidence(fresh_M, fresh_N, result.p2p, result.C, result.landmarks, result.history)
            np.testing.assert_allclose(conf, ref, rtol=0, atol=1e-12)
    finally:
        solver.distances = original


def test_a_cancelled_rematch_stops_between_steps(pair):
    M, N, perm = pair
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, threads=1)
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3

    results = list(session.rematch(_landmarks(perm, [3]), full=True, cancel=cancel))
    assert results == [] and session.cancelled
    results = list(session.rematch(_landmarks(perm, [3]), full=False))
    assert [r.stage for r in results] == ["fast"] and not session.cancelled


def test_warm_start_from_the_previous_map_and_bad_landmarks(pair):
    M, N, perm = pair
    session = PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)
    (first,) = session.rematch(None)
    (second,) = session.rematch(_landmarks(perm, [40]), warm_start="previous")
    assert second.init.info["initialiser"] == "previous"
    assert second.init.C.shape == (INIT["k"], INIT["k"])
    assert second.p2p[40] == perm[40]
    with pytest.raises(Exception, match="target"):
        list(session.rematch(np.array([[0, N.n_vertices + 5]])))
    with pytest.raises(ValueError, match="warm_start"):
        list(session.rematch(None, warm_start="later"))


def _cli(*args):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_cli_writes_confidence_and_suggestions_in_file_order(tmp_path):
    # the target file has a duplicated vertex and an isolated one: outputs still follow the file's vertices
    V, F = bumpy_torus(30, 14)
    write_off(tmp_path / "src.off", V, F)
    V2 = np.vstack([V, V[10], [[5.0, 5.0, 5.0]]])
    F2 = F.copy()
    F2[F2 == 10] = len(V)
    F2[0] = F[0]
    write_off(tmp_path / "tgt.off", V2, F2)
    conf, sug = tmp_path / "conf.txt", tmp_path / "sug.txt"
    r = _cli("match", tmp_path / "src.off", tmp_path / "tgt.off", "--set", "k_max=30", "--set", "k_step=3",
             "--confidence", conf, "--suggestions", sug, "--n-suggestions", "4", "--quiet")
    assert r.returncode == 0, r.stderr
    lines = conf.read_text().splitlines()
    assert lines[0].startswith("#")
    values = np.loadtxt(conf)
    assert len(values) == len(V2) and values.min() >= 0 and values.max() <= 1
    assert values[len(V)] == values[10]  # the duplicate shares its vertex's confidence
    assert values.mean() > 0.8  # identical geometry: a reliable map
    text = sug.read_text()
    assert "0-based" in text and "index-base: 0" in text
    picks = np.loadtxt(sug, dtype=int)
    assert len(picks) == 4 and len(set(picks.tolist())) == 4
    assert picks.max() < len(V2) and len(V) + 1 not in picks  # never the isolated (removed) vertex
    bad = _cli("match", tmp_path / "src.off", tmp_path / "tgt.off", "--suggestions", sug, "--n-suggestions", "0")
    assert bad.returncode == 2 and "--n-suggestions" in bad.stderr


def test_a_refiner_without_samples_runs_one_stage(pair):
    M, N, perm = pair
    session = PairSession(M, N, init_params=INIT, refiner="nn", threads=1)
    results = list(session.rematch(_landmarks(perm, [3, 9])))
    assert [r.stage for r in results] == ["full"]
    assert results[0].p2p[9] == perm[9]


def test_prepare_warms_the_descriptor_operators_without_a_hypothesis_search(pair, monkeypatch):
    # prepare() used to run the whole landmark-free search only for its cached operators
    from corrkit import hypotheses

    M, N, perm = pair
    M, N = Shape(M.vertices, M.faces), Shape(N.vertices, N.faces)  # fresh caches
    searches = []
    original_search = hypotheses.search_hypotheses
    monkeypatch.setattr(hypotheses, "search_hypotheses",
                        lambda *a, **kw: searches.append(1) or original_search(*a, **kw))
    session = PairSession(M, N, init_params={**INIT, "search": "auto"}, refine_params=PARAMS,
                          fast_params={"samples": 200}, threads=1)
    session.prepare(confidence=False)
    assert searches == []
    computed = []
    original = fmap.orientation_operators

    def counting(V, F, evecs, descriptors, setup=None):
        computed.append(descriptors.shape[1])
        return original(V, F, evecs, descriptors, setup)

    monkeypatch.setattr(fmap, "orientation_operators", counting)
    list(session.rematch(_landmarks(perm, [3, 150])))
    assert searches == [1]  # two landmarks: the re-fit searches
    # only the two new landmarks' columns (16 each) on each shape: the landmark-free ones were warm
    assert computed == [32, 32]
