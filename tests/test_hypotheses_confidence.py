"""The confidence stage of the hypothesis search (issue 16, round 10): refined finalists, the most confident kept.

On the y-symmetric body of test_hypotheses against a permuted, rotated copy of itself: a planted
scrambled hypothesis (the functional map of a random pointwise map) ranked first by its score is
rejected because its refined map is less confident; the true map beats the mirror image; the stage
is skipped, or stops after the winner, as declared.
"""

import numpy as np
import pytest
from test_hypotheses import K_EIG, _errors, rotated_body_pair

from corrkit.hypotheses import Candidate, confidence_rerank, probe_map
from corrkit.map_scores import probe_confidence
from corrkit.sampled_pair import SampledPair


@pytest.fixture(scope="module")
def body_pair():
    """The symmetric body and a permuted, rotated, moved copy: ``(M, N, perm, mirror)``."""
    return rotated_body_pair()


def _candidates(M, N, perm, mirror, k: int = 20):
    """A scrambled hypothesis (the functional map of a random pointwise map) scored first, the
    mirror image second, the true map third; each with the sampled map of its ``C`` (distinct)."""
    phM, phN = M.eigenbasis(k)[1], N.eigenbasis(k)[1]

    def fmap_of(p2p):
        return phN.T @ (N.mass[:, None] * phM[p2p])

    pair = SampledPair.build(M, N, k, samples=300)
    out = []
    for label, p2p, score in (("scrambled", np.random.default_rng(0).permutation(len(perm)), 1.0),
                              ("mirror", mirror[perm], 1.05), ("true", perm, 1.1)):
        C = fmap_of(p2p)
        c = Candidate(label, C, C=C, q=pair.match(C), scores={})
        c.score = score
        out.append(c)
    assert len({c.q.tobytes() for c in out}) == 3
    return out


def test_probe_confidence_trusts_the_true_map_more_than_the_mirror_and_a_scrambled_one(body_pair):
    M, N, perm, mirror = body_pair
    rng = np.random.default_rng(0)
    noisy = perm.copy()
    swap = rng.choice(len(perm), len(perm) // 3, replace=False)
    noisy[swap] = perm[rng.permutation(swap)]  # a third of the matches scrambled
    true, mirrored, scrambled = (probe_confidence(M, N, p) for p in (perm, mirror[perm], noisy))
    # an exact isometry saturates the model (residual and commute at 0): the mirror's flipped
    # one-rings lower it only a little, a scrambled third a lot
    assert true > mirrored and true > scrambled + 0.05
    assert probe_confidence(M, N, perm) == true  # deterministic


def test_a_planted_scrambled_winner_is_rejected_by_the_refined_maps_confidence(body_pair):
    M, N, perm, mirror = body_pair
    cands = _candidates(M, N, perm, mirror)
    # the wrong hypotheses stay wrong after the probe's refinement (else the test proves nothing)
    for c in cands[:2]:
        assert _errors(M, probe_map(M, N, c.C0), perm, mirror)[0] > 0.05, c.label
    assert _errors(M, probe_map(M, N, cands[2].C0), perm, mirror)[0] < 0.05
    best, record = confidence_rerank(M, N, cands, 0, finalists=2, threshold=1.0)
    assert best == 1 and record["rescue"] and record["refined"] == [0, 1]  # only two refined: the mirror wins
    assert cands[1].scores["confidence"] > cands[0].scores["confidence"] and "confidence" not in cands[2].scores
    assert record["confidence"] == [cands[0].scores["confidence"], cands[1].scores["confidence"]]
    cands = _candidates(M, N, perm, mirror)
    best, record = confidence_rerank(M, N, cands, 0, finalists=3, threshold=1.0)
    assert best == 2 and record["refined"] == [0, 1, 2]  # the true map is the most confident of all three
    again = _candidates(M, N, perm, mirror)
    assert confidence_rerank(M, N, again, 0, finalists=3, threshold=1.0) == (best, record)  # deterministic


def test_the_runner_up_is_refined_only_below_the_threshold_and_the_stage_can_be_off(body_pair):
    M, N, perm, mirror = body_pair
    cands = _candidates(M, N, perm, mirror)
    best, record = confidence_rerank(M, N, cands, 0, finalists=2, threshold=0.0)  # the winner is trusted
    assert best == 0 and not record["rescue"] and record["refined"] == [0]
    assert "confidence" not in cands[1].scores
    cands = _candidates(M, N, perm, mirror)
    assert confidence_rerank(M, N, cands, 0, finalists=1) == (0, {"refined": [], "confidence": [], "rescue": False})
    assert all("confidence" not in c.scores for c in cands)


def test_search_records_the_confidence_stage_and_is_deterministic(body_pair):
    from corrkit.initial import descriptor_fmap

    M, N, perm, mirror = body_pair
    runs = [descriptor_fmap(M, N, None, descriptor_k=K_EIG, hypotheses=8, seed=5, confidence_finalists=2)
            for _ in range(2)]
    a, b = runs
    rec = a.info["search"]["confidence"]
    assert rec == b.info["search"]["confidence"] and np.array_equal(a.C, b.C)
    assert rec["refined"][0] in range(9) and len(rec["confidence"]) == len(rec["refined"]) >= 1
    assert a.info["search"]["selected"] in rec["refined"]
    assert "confidence" in a.info["search"]["timings"]
    assert _errors(M, a.p2p, perm, mirror)[0] < 0.1  # the identity, not the mirror
    off = descriptor_fmap(M, N, None, descriptor_k=K_EIG, hypotheses=8, seed=5, confidence_finalists=0)
    assert "confidence" not in off.info["search"] and "confidence" not in off.info["search"]["timings"]
    with pytest.raises(Exception, match="confidence_finalists"):
        descriptor_fmap(M, N, None, descriptor_k=K_EIG, confidence_finalists=-1)
