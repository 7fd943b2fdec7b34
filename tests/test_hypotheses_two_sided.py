"""The two-sided (bijective) coarse ZoomOut of the hypothesis search (corrkit.hypotheses)."""

from __future__ import annotations

import numpy as np
from test_hypotheses import K_EIG, _errors, _sign_flipped, body_pair  # noqa: F401 (fixture)

from corrkit.hypotheses import SampledPair
from corrkit.map_scores import SampleGeometry


def _synthetic_pair(n: int = 80, k: int = 10, seed: int = 0):
    """A SampledPair whose target samples are a permutation of the source samples: ``phi_N = phi_M[q]``."""
    rng = np.random.default_rng(seed)
    phi_M = rng.normal(size=(n, k))
    q = rng.permutation(n)
    phi_N = phi_M[q]
    Q, R = np.linalg.qr(phi_N)
    ev = np.arange(k, dtype=float)
    idx = np.arange(n)
    return SampledPair(None, None, ev, ev, phi_M, phi_N, idx, idx, Q, R), q


def test_two_sided_fit_of_a_map_and_its_inverse_is_exact_and_the_inverse_counts():
    pair, q = _synthetic_pair()
    p = np.argsort(q)  # the inverse: source sample -> target sample
    k = pair.k
    C = pair.fmap_both(q, p, k)
    assert np.allclose(C, np.eye(k), atol=1e-10)
    assert np.allclose(C, pair.fmap(q, k), atol=1e-10)
    # a wrong inverse map pulls the fit away from the one-sided one
    p_wrong = np.random.default_rng(1).permutation(len(q))
    assert not np.allclose(pair.fmap_both(q, p_wrong, k), pair.fmap(q, k), atol=1e-3)
    # both nearest-neighbour maps of the exact C are the map and its inverse
    q2, p2 = pair.match_both(np.eye(k))
    assert np.array_equal(q2, q) and np.array_equal(p2, p)


def test_two_sided_refinement_keeps_the_planted_hypothesis_first(body_pair):  # noqa: F811
    from corrkit.hypotheses import Candidate, refine_candidates, select

    M, N, perm, mirror = body_pair
    k = 8
    evM, phM = M.eigenbasis(k)
    evN, phN = N.eigenbasis(k)

    def fmap_of(p2p):
        return phN.T @ (N.mass[:, None] * phM[p2p])

    C_true = fmap_of(perm)
    wrong = [Candidate("mirror", fmap_of(mirror[perm])),
             Candidate("scrambled", fmap_of(np.random.default_rng(0).permutation(len(perm))))] + [
        Candidate(f"flip {s}", _sign_flipped(C_true, s)) for s in ([1, -1, 1, 1], [1, 1, -1, 1], [1, -1, -1, 1])]
    candidates = wrong[:2] + [Candidate("true", C_true)] + wrong[2:]
    pair = SampledPair.build(M, N, 24, samples=300)
    geom = SampleGeometry.build(pair, distances=False)
    refine_candidates(pair, geom, candidates, 24, 4, two_sided=True)
    for c in wrong:
        assert _errors(M, pair.dense(c.C), perm, mirror)[0] > 0.05, c.label
    true, mirrored = _errors(M, pair.dense(candidates[2].C), perm, mirror)
    assert true < 0.05 < mirrored
    assert select(candidates) == 2


def test_search_coarse_option_reaches_the_search(body_pair):  # noqa: F811
    from corrkit.initial import descriptor_fmap

    M, N, perm, mirror = body_pair
    runs = {mode: descriptor_fmap(M, N, None, descriptor_k=K_EIG, search="on", hypotheses=8, search_coarse=mode)
            for mode in ("auto", "two_sided", "one_sided")}
    cands = {m: r.info["search"]["candidates"] for m, r in runs.items()}
    assert cands["auto"] == cands["two_sided"]  # without landmarks, auto is two-sided
    assert cands["one_sided"] != cands["two_sided"]  # another refinement: other coarse scores
    for r in runs.values():
        true, mirrored = _errors(M, r.p2p, perm, mirror)
        assert true < 0.1 < 0.2 < mirrored
