"""The previous map as a candidate of the hypothesis search after an edit (warm_start="candidate")."""

import inspect

import numpy as np
import pytest
from meshes import icosphere, permuted_copy
from scipy.spatial import cKDTree

from corrkit import descriptor_fit
from corrkit.hypotheses import extra_candidates
from corrkit.initial import _EXTRA_CANDIDATES, search_candidates
from corrkit.maps import p2p_to_fmap
from corrkit.rematch import WARM_START, WARM_STARTS, PairSession
from corrkit.shape import Shape

PARAMS = {"k_max": 24, "k_step": 4, "smooth_steps": 1}
INIT = {"k": 10, "descriptor_k": 24}


@pytest.fixture(scope="module")
def mirrored():
    """A shape with exactly one reflective symmetry (x -> -x), a permuted copy, and the mirror."""
    V, F = icosphere(4)
    bump = np.exp(-8 * np.sum((V - np.array([0.0, 0.6, 0.8])) ** 2, axis=1))
    W = V * np.array([1.0, 0.7, 0.5]) + 0.25 * bump[:, None] * V  # symmetric in x only
    dist, mirror = cKDTree(W).query(W * np.array([-1.0, 1.0, 1.0]))
    assert dist.max() < 1e-9
    V2, F2, perm = permuted_copy(W, F, seed=4)
    return Shape(W, F), Shape(V2, F2), perm, mirror


def _session(M, N):
    return PairSession(M, N, init_params=INIT, refine_params=PARAMS, fast_params={"samples": 200}, threads=1)


def _error(M, perm, p2p):
    return float(np.linalg.norm(M.vertices[p2p] - M.vertices[perm], axis=1).mean())


def _plant_mirror_fits(monkeypatch, M, N, perm, mirror):
    """Make every fit of a re-match the mirror image; returns a one-landmark pair ``(1, 2)`` on the
    symmetry plane, which the mirror fits exactly as well as the right map does, and its target vertex."""
    k = INIT["k"]
    C_mirror = p2p_to_fmap(mirror[perm], M.eigenbasis(k)[1], N.eigenbasis(k)[1], None)
    monkeypatch.setattr(descriptor_fit.DescriptorFit, "solve", lambda self, *a, **kw: C_mirror.copy())
    monkeypatch.setattr(descriptor_fit.DescriptorFit, "solve_signs",
                        lambda self, signs, *a, **kw: [C_mirror.copy() for _ in signs])
    j = int(np.flatnonzero(np.abs(N.vertices[:, 0]) < 1e-9)[0])
    return np.array([[perm[j], j]]), j


def test_a_landmark_the_mirror_also_fits_keeps_the_good_previous_map(mirrored, monkeypatch):
    M, N, perm, mirror = mirrored
    session = _session(M, N)
    (first,) = session.rematch(None)
    assert _error(M, perm, first.p2p) < 0.1  # the automatic map is right (the mirror is ~1.0 off)
    # Plant the failure: every fit of the re-match is the mirror image, which fits a landmark on
    # the symmetry plane exactly as well as the right map does.
    lm, j = _plant_mirror_fits(monkeypatch, M, N, perm, mirror)
    assert mirror[perm[j]] == perm[j]
    results = {}
    for warm in ("init", "candidate"):
        session.previous = first
        (results[warm],) = session.rematch(lm, warm_start=warm)
    assert _error(M, perm, results["init"].p2p) > 0.5  # the re-fit flips the map ...
    assert _error(M, perm, results["candidate"].p2p) < 0.1  # ... the previous map, offered, wins
    search = results["candidate"].init.info["search"]
    assert search["label"] == "previous" and search["candidates"][-1]["label"] == "previous"
    assert results["candidate"].init.info["warm_start"] == "candidate"
    assert results["candidate"].p2p[j] == perm[j]
    assert _EXTRA_CANDIDATES.get() == ()  # the offer does not outlive the re-match


def test_candidate_is_deterministic_and_the_first_match_is_unchanged(mirrored):
    M, N, perm, _ = mirrored
    maps = {}
    for warm in ("init", "candidate"):
        session = _session(M, N)
        (first,) = session.rematch(None, warm_start=warm)  # no previous map: nothing to offer
        maps[warm] = first
        # with landmarks but no previous map, "candidate" is the plain re-fit too
        (fresh,) = _session(M, N).rematch(np.array([[perm[5], 5]]), warm_start=warm)
        maps[warm, "lm"] = fresh
    for key in ("init", "lm"):
        a, b = (maps["init"], maps["candidate"]) if key == "init" else (maps["init", "lm"], maps["candidate", "lm"])
        np.testing.assert_array_equal(a.p2p, b.p2p)
        np.testing.assert_array_equal(a.C, b.C)
    assert "warm_start" not in maps["candidate"].init.info
    lm = np.array([[perm[40], 40], [perm[900], 900]])
    runs = []
    for _ in range(2):
        session = _session(M, N)
        session.previous = maps["init"]
        (r,) = session.rematch(lm, warm_start="candidate")
        runs.append(r)
    np.testing.assert_array_equal(runs[0].p2p, runs[1].p2p)
    np.testing.assert_array_equal(runs[0].C, runs[1].C)
    assert runs[0].init.info["search"]["candidates"][-1]["label"] == "previous"
    assert "candidate" in WARM_STARTS
    # the product's re-match (the app, the simulated user) offers the previous map by default
    assert inspect.signature(PairSession.rematch).parameters["warm_start"].default == WARM_START == "candidate"


def test_extra_candidates_are_resized_and_the_offer_is_scoped():
    C = np.arange(16.0).reshape(4, 4)
    (small,), (big,) = extra_candidates([("p", C)], 3), extra_candidates([("q", C)], 6)
    assert small.label == "p" and small.C0.shape == (3, 3) and np.array_equal(small.C0, C[:3, :3])
    assert big.C0.shape == (6, 6) and np.array_equal(big.C0[:4, :4], C) and not big.C0[4:].any()
    assert extra_candidates(None, 3) == []
    with search_candidates(("p", C)):
        assert _EXTRA_CANDIDATES.get()[0][0] == "p"
        with search_candidates():
            assert _EXTRA_CANDIDATES.get() == ()
    assert _EXTRA_CANDIDATES.get() == ()


def test_the_shown_map_is_offered_when_the_session_has_no_previous_result(mirrored, monkeypatch):
    # The app's Run computes the automatic map outside the correction's session: before flip13 the
    # first click after a Run re-fitted with nothing offered, and a planted mirror fit won.
    M, N, perm, mirror = mirrored
    (first,) = _session(M, N).rematch(None)  # "the Run", in another session
    assert _error(M, perm, first.p2p) < 0.1
    lm, _ = _plant_mirror_fits(monkeypatch, M, N, perm, mirror)
    (without,) = _session(M, N).rematch(lm)
    assert _error(M, perm, without.p2p) > 0.5  # nothing offered: the mirror re-fit
    session = _session(M, N)
    (kept,) = session.rematch(lm, shown=first.p2p)
    assert _error(M, perm, kept.p2p) < 0.1
    assert kept.init.info["search"]["label"] == "previous"
    # the offered map is the shown map's own functional map: an isometric copy's is orthogonal
    k = INIT["k"]
    C = session.shown_fmap(first.p2p, k)
    assert np.abs(C.T @ C - np.eye(k)).max() < 0.2
    with pytest.raises(ValueError, match="one source vertex per target vertex"):
        session.shown_fmap(first.p2p[:-1], k)


def test_the_session_own_last_result_is_offered_as_before_when_it_is_the_map_shown(mirrored, monkeypatch):
    M, N, perm, _ = mirrored
    session = _session(M, N)
    (first,) = session.rematch(None)
    offered = []
    real = search_candidates

    def spy(*candidates):
        offered.extend(candidates)
        return real(*candidates)

    monkeypatch.setattr("corrkit.initial.search_candidates", spy)
    list(session.rematch(np.array([[perm[5], 5]]), shown=first.p2p.copy()))
    assert len(offered) == 1
    k = INIT["k"]
    np.testing.assert_array_equal(offered[0][1], first.C[:k, :k])  # the truncated C, not a projection
    # a shown map with unmatched vertices (-1) is not offered (and is no error)
    partial_map = first.p2p.copy()
    partial_map[:10] = -1
    offered.clear()
    list(_session(M, N).rematch(np.array([[perm[5], 5]]), shown=partial_map))
    assert offered == []
